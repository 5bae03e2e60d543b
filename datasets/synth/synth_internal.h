// Internals of the capture generator shared by synth*.cc (not part of the public API).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "body/body_model.h"
#include "datasets/synth/synth.h"

namespace vipcap::synth_internal {

// Sub-seed components (SynthSubSeed(seed, component, index)). Fixed forever: changing one
// changes every capture of that seed.
enum Component : uint64_t {
  kBetas = 1,            // index: wearer
  kMount = 2,            // index: SensorIndex(p, s): ψ, bone_from_sensor, biases
  kOrientationNoise = 3,
  kAccNoise = 4,
  kGyroNoise = 5,
  kHeadingDrift = 6,
  kHeadingJumps = 7,
  kDropouts = 8,
  kCamera = 9,
  kBoard = 10,
  kBystander = 11,       // index: bystander
  kDetectionFrame = 12,  // index: video frame (whole-frame miss, people order)
  kDetectionPerson = 13, // index: DetectionIndex(frame, person)
  kScene = 14,
  kColors = 15,          // index: person (wearers 0.., bystanders kBystanderBase + b)
  kHeadingRate = 16,     // index: SensorIndex(p, s): the constant drift rate
  kSiteOffset = 17,      // index: SensorIndex(p, s): the moved sensor site
  kKeypointBias = 18,    // index: person (as kColors): the per-keypoint offsets b_k
};
inline constexpr int kBystanderBase = 1 << 16;
inline uint64_t SensorIndex(int person, int sensor) {
  return (static_cast<uint64_t>(person) << 8) | static_cast<uint64_t>(sensor);
}
inline uint64_t DetectionIndex(int frame, int person) {
  return (static_cast<uint64_t>(frame) << 20) | static_cast<uint64_t>(person);
}

inline constexpr double kPi = 3.14159265358979323846;
inline double DegToRad(double deg) { return deg * kPi / 180.0; }

// J(β) (24×3) and the lowest y of the shaped rest mesh.
RowMatrixX3d RestJointsOf(const BodyModel& model, const Eigen::VectorXd& betas);
double RestSoleY(const BodyModel& model, const Eigen::VectorXd& betas);
double RestHeight(const BodyModel& model, const Eigen::VectorXd& betas);

// Rotation about y_G by `angle` (rad).
Eigen::Matrix3d RotY(double angle);

// Posed joints (J×3, world) of one frame.
RowMatrixX3d PosedJoints(const BodyModel& model, const double* pose72,
                         const Eigen::VectorXd& betas, const Eigen::Vector3d& trans);
// All skinned vertices (V×3, world) of one frame.
RowMatrixX3d PosedVertices(const BodyModel& model, const double* pose72,
                           const Eigen::VectorXd& betas, const Eigen::Vector3d& trans);

// synth_imu.cc: fills person->sensors and person->imu from person->motion (IMU rate).
void SynthesizeImu(const BodyModel& model, const SynthOptions& options, int person_index,
                   SynthPerson* person, SynthStats* stats);

// synth_camera.cc
// Gaussian-smoothed centroid (x, z) of the wearers' pelvis joints at IMU-clock time t.
class CentroidPath {
 public:
  CentroidPath(const BodyModel& model, const std::vector<SynthPerson>& persons, double sigma_s);
  Eigen::Vector2d At(double t) const;
  // Raw pelvis (x, z) of every wearer at every IMU sample.
  const std::vector<std::vector<Eigen::Vector2d>>& pelvis_xz() const { return pelvis_xz_; }
  double mean_pelvis_height() const { return mean_pelvis_y_; }
  double rate() const { return rate_; }
  int num_samples() const { return static_cast<int>(centroid_.size()); }

 private:
  std::vector<Eigen::Vector2d> centroid_;  // raw centroid per IMU sample
  std::vector<std::vector<Eigen::Vector2d>> pelvis_xz_;
  double rate_ = 0.0, sigma_s_ = 0.0, mean_pelvis_y_ = 0.0;
};

// Camera trajectory (cam_from_world at capture->video_times), intrinsics, boards, room size.
void PlanCameraAndBoards(const BodyModel& model, const CentroidPath& centroid,
                         SynthCapture* capture);

// synth_detections.cc: capture->detections, the clean COCO-18 poses2d of each wearer
// (*wearer_poses2d, P × N) and of each bystander (*bystander_poses2d).
void SynthesizeDetections(const BodyModel& model, SynthCapture* capture,
                          std::vector<std::vector<Pw3dKeypoints>>* wearer_poses2d,
                          std::vector<std::vector<Pw3dKeypoints>>* bystander_poses2d);

}  // namespace vipcap::synth_internal
