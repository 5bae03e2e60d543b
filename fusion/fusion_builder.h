// INTERNAL to fusion/ (and its tests): the fusion problem as it is built. Not part of the API —
// callers use SolveFusion (fusion/fusion.h); this header exists so tests/fusion can build the
// problem of a tiny capture step by step and look at what each family of terms adds.
//
// One object owns the states, every parameter block and the Ceres problem (docs/fusion.md,
// "Stages"). SolveFusion calls the steps in this order:
//   StartStates, LinkCamera, CreateProblem, PrepareHeadingDrift, PrepareCameraBlocks,
//   PrepareSurfacePoints, CollectReprojectionRecords, AddPersonTerms, AddReprojectionTerms,
//   AddCameraTerms, MakeOrdering, Solve, EstimateUncertainty, WriteOutputs.
// AddPersonTerms is the list of the per-person families (one function each, called per person
// in this order — the order of the residual blocks is the solver's, so it is part of the
// result): AddPoseBlocks, SelectHeadingSensors, AddInertialTerms, AddPriorTerms,
// AddSmoothnessTerms, AddPoseAccelerationTerms, AddHeadingDriftTerms, HoldTranslationGauge.
// A new family is one new function and one line in that list.
//
// The members are public on purpose (the tests read them); nothing outside fusion/ and
// tests/fusion may include this header.
#pragma once

#include <array>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <ceres/ceres.h>

#include "fusion/fusion.h"
#include "inertial/body_kinematics.h"
#include "inertial/rotation_manifold.h"

namespace vipcap::internal {

// Every person's kinematics cache as the problem's one evaluation callback.
class CompositeCallback : public ceres::EvaluationCallback {
 public:
  explicit CompositeCallback(std::vector<KinematicsCache*> caches) : caches_(std::move(caches)) {}
  void PrepareForEvaluation(bool evaluate_jacobians, bool new_evaluation_point) override {
    for (KinematicsCache* c : caches_) c->PrepareForEvaluation(evaluate_jacobians, new_evaluation_point);
  }

 private:
  std::vector<KinematicsCache*> caches_;
};

struct SurfacePoint {
  int joint;
  Eigen::Vector3d offset;  // in joint's frame (rest pose: F^G-aligned), m
};

struct ReprojectionRecord {
  int person, video_frame, state_frame, joint;
  Eigen::Vector2d observed;
  double confidence;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in joint's frame: a surface keypoint
  int point = -1;  // which point of the person: the joint, or kAlignmentJoints + surface index
};

// Per sensor of person p: is its heading observed by the video (FusionOptions::heading_sensors
// "observed")? At least two distinct points below the sensor's bone, each detected in at least
// min_fraction of the frames the person has any detection in; never a sensor on the root.
std::vector<bool> HeadingObservedSensors(const BodySetup& setup,
                                         const std::vector<ReprojectionRecord>& records, int p,
                                         double min_fraction);

class FusionBuilder {
 public:
  // The inputs are held by reference: they must outlive the builder.
  FusionBuilder(const std::vector<FusionPerson>& persons_in, const FusionCamera& camera_in,
                const PosePrior& prior_in, const FusionOptions& options_in, bool quiet_in)
      : persons(persons_in), camera(camera_in), prior(prior_in), options(options_in), quiet(quiet_in),
        P(static_cast<int>(persons_in.size())),
        num_video(static_cast<int>(camera_in.cam_from_traj.size())) {}

  // -- The steps, in SolveFusion's order.
  void StartStates();                 // stage 1: SIP's solution, or the video-only start
  void LinkCamera();                  // stage 2: traj_from_world, translation offsets
  void CreateProblem();               // the kinematics caches and the Ceres problem
  void PrepareHeadingDrift();         // knots (all sensors) and the heading_sensors names
  void PrepareCameraBlocks();         // the 6-blocks per video frame and the 7-block
  void PrepareSurfacePoints();        // surface keypoints as points fixed in a joint's frame
  void CollectReprojectionRecords();  // the 2D observations that get a term
  void AddPersonTerms();              // the per-person families below, per person
  void AddReprojectionTerms();        // joints and surface points (Huber)
  void AddCameraTerms();              // camera priors or constant cameras; the 7-block's freedom
  void MakeOrdering();                // Ceres' elimination order
  void Solve();                       // banded LM or Ceres
  void EstimateUncertainty();         // while the problem is alive
  void WriteOutputs();                // cameras, similarity, per-person statistics

  // -- The per-person families (AddPersonTerms' list).
  void AddPoseBlocks(int p);             // active joints (manifold by option) and translations
  void SelectHeadingSensors(int p);      // sensors not estimated lose their knots
  void AddInertialTerms(int p);          // orientation and acceleration (use_imu)
  void AddPriorTerms(int p);             // pose prior and joint limits
  void AddSmoothnessTerms(int p);        // translation smoothness
  void AddPoseAccelerationTerms(int p);  // joint angular acceleration (σ > 0)
  void AddHeadingDriftTerms(int p);      // curvature and gauge priors of δ, first knot anchored
  void HoldTranslationGauge(int p);      // no detection at all: frame 0's translation held

  // Person p's heading drift as the inertial terms see it: null when not estimated.
  HeadingDrift* DriftOf(int p);
  // RMS of the reprojection residuals (px, before the loss) per person, and of the inliers.
  void ReprojectionRms(std::vector<double>* per_person, std::vector<double>* per_person_inlier) const;
  FusionOutput TakeOutput() { return std::move(out); }

  const std::vector<FusionPerson>& persons;
  const FusionCamera& camera;
  const PosePrior& prior;
  const FusionOptions& options;
  const bool quiet;
  const int P, num_video;
  const std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  FusionOutput out;
  FusionSummary& summary = out.summary;
  std::vector<std::unique_ptr<KinematicsCache>> caches;
  std::vector<KinematicsCache*> cache_ptrs;
  std::unique_ptr<CompositeCallback> callback;
  AxisAngleRightManifold rotation_manifold;  // one instance for every pose block
  std::unique_ptr<ceres::Problem> problem;   // after the callback and the manifold it uses
  bool heading_all = false, heading_observed = false;
  std::vector<std::string> heading_sensors;
  std::vector<std::array<double, 6>> cam_blocks;
  std::array<double, 7> sim_block;
  std::vector<std::vector<SurfacePoint>> surface_points;
  std::vector<ReprojectionRecord> records;
  std::vector<std::vector<std::string>> heading_estimated;  // sensor names, per person
  std::vector<bool> cam_used;
  const double huber = options.reprojection_huber;  // residuals are in σ units
  std::vector<ceres::ResidualBlockId> reprojection_ids;
  std::shared_ptr<ceres::ParameterBlockOrdering> ordering;
  std::vector<double> rms_initial;  // per person, before the solve (px)
};

}  // namespace vipcap::internal
