// Runs the COLMAP command-line pipeline (feature_extractor -> sequential/exhaustive matcher ->
// mapper) headless and CPU-only on a folder of images, and reads back the largest model.
//
// Work-folder layout (the folder must not already hold a run):
//   <work>/database.db                 COLMAP's feature/match database
//   <work>/sparse/0, sparse/1, ...     mapper models (binary)
//   <work>/logs/1_feature_extractor.log, 2_<matcher>.log, 3_mapper.log
//                                      each step's command line and full stdout+stderr
//   <work>/<name>/sparse, <work>/logs/3_mapper_<name>.log
//                                      a second mapping of the same database (RemapColmap)
// Progress (step names, times) goes to stderr unless quiet. COLMAP runs with
// QT_QPA_PLATFORM=offscreen and use_gpu 0, so it needs neither a display nor CUDA.
//
// Errors (vipcap::Error; InputError for the image/work folders): colmap not found (PATH
// searched), a step that fails (its exit code or signal and the log path), no model, or fewer
// registered images than min_registered_fraction of the input.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "vision/colmap_model.h"

namespace vipcap {

// Intrinsics known in advance (e.g. from an OpenCV calibration): given to the feature
// extractor and held fixed by the mapper's bundle adjustment.
struct ColmapKnownIntrinsics {
  ColmapCameraModel model = ColmapCameraModel::kPinhole;  // typically kPinhole or kOpenCv
  std::vector<double> params;  // COLMAP order and pixel convention (px; distortion unitless)
  bool Check() const;          // params.size() matches the model, all finite, focal > 0
};

// COLMAP intrinsics from an OpenCV calibration (K with OpenCV's pixel convention, distortion
// as cv::calibrateCamera gives it: empty, 4, 5 or 8 coefficients k1 k2 p1 p2 [k3 [k4 k5 k6]]):
// PINHOLE when every coefficient is 0, OPENCV when only k1 k2 p1 p2 are non-zero, else
// FULL_OPENCV. cx, cy are shifted by +0.5 px (COLMAP: top-left pixel centre at (0.5, 0.5)).
// Throws vipcap::Error for another coefficient count, skew, or non-finite values.
ColmapKnownIntrinsics ColmapIntrinsicsFromOpenCv(const Eigen::Matrix3d& K,
                                                 const std::vector<double>& distortion);

enum class ColmapMatcher {
  kSequential,  // video/walk order: each image against its `sequential_overlap` successors
                // (plus COLMAP's quadratic overlap: successors 2^k further)
  kExhaustive,  // every pair (O(N^2); for unordered photos)
};

struct ColmapRunnerOptions {
  std::string colmap = "colmap";  // executable: a bare name is looked up on $PATH, else a path
  int max_image_size = 1600;      // px, longest side images are downscaled to for SIFT
  ColmapMatcher matcher = ColmapMatcher::kSequential;
  int sequential_overlap = 10;    // images, successors matched by the sequential matcher
  std::optional<ColmapKnownIntrinsics> known_intrinsics;  // unset: SIMPLE_RADIAL, refined
  // Mapper thresholds. COLMAP's defaults (16 deg, 100, 30, 1.5 deg, 1.5 deg) suit wide-baseline
  // photo collections; a camera walking forward has little parallax between neighbouring
  // frames, so the defaults here are looser (sfm-lund: 21/29 registered with COLMAP's
  // triangulation angles, 29/29 with these). The initial-pair angle is 4°: at COLMAP's 16° the
  // Lund mapper sometimes finds no initial pair at all (exit 1), and no angle avoids the
  // occasional twisted model of a short synthetic clip (docs/camera-trajectory.md).
  double init_min_tri_angle_deg = 4.0;   // deg, min triangulation angle of the initial pair
  int init_min_num_inliers = 50;         // matches, min inliers of the initial pair
  int abs_pose_min_num_inliers = 15;     // matches, min 2D-3D inliers to register an image
  double tri_min_angle_deg = 0.5;        // deg, min angle to triangulate a new point
  double filter_min_tri_angle_deg = 0.5;  // deg, points below are filtered after BA
  double min_registered_fraction = 0.5;  // of the input images, in [0, 1]; below = Error
  int num_threads = -1;                  // threads of feature extraction and matching; -1 =
                                         // all cores
  // Threads of the mapper; -1 = all cores. 1 by default for determinism: COLMAP 3.8 keeps one
  // RANSAC PRNG per thread, each seeded with the same --random_seed, so with several mapper
  // threads which estimate draws which numbers depends on thread scheduling, and the model
  // (even the chosen initial pair) varies from run to run. One thread: the same database gives
  // the same model. The mapper is the cheap step on video clips (extraction and matching
  // dominate, docs/camera-trajectory.md).
  int mapper_num_threads = 1;
  // The mapper's --random_seed (RANSAC draws). Another seed on the same database may choose
  // another initial pair: how RemapColmap gets a second, independent model.
  int random_seed = 0;
  bool quiet = false;                    // no progress on stderr
  bool Check() const;
};

struct ColmapRunSummary {
  ColmapModel model;                      // the largest model (most registered images)
  std::string model_folder;               // <work>/sparse/<k> it was read from
  int num_models = 0;                     // models the mapper wrote
  int num_input_images = 0;
  std::vector<std::string> registered;    // image names (relative to the image folder), sorted
  std::vector<std::string> unregistered;  // input images not in the model, sorted
  double extract_seconds = 0.0, match_seconds = 0.0, map_seconds = 0.0;  // wall time (s)

  // "29/29 images registered (model 0 of 1), 1326 points, mean track length 4.00; extract
  // 24.0 s, match 122.9 s, map 5.7 s"
  std::string BriefReport() const;
};

// Runs the three steps on every image under `image_folder` (recursively; .jpg/.jpeg/.png/.tif/
// .tiff/.bmp, any case) with `work_folder` as the work folder (created if needed).
ColmapRunSummary RunColmap(const std::string& image_folder, const std::string& work_folder,
                           const ColmapRunnerOptions& options = {});

// Runs the mapper alone again on the database of an earlier RunColmap in `work_folder`, with
// `options` (typically another random_seed), into <work>/<name>/sparse, its log in
// <work>/logs/3_mapper_<name>.log; reads the largest model with the same checks as RunColmap.
// `previous` supplies the extraction and matching times reported. InputError when the work
// folder holds no database.db or <name>/sparse already holds a model.
ColmapRunSummary RemapColmap(const std::string& image_folder, const std::string& work_folder,
                             const ColmapRunSummary& previous, const std::string& name,
                             const ColmapRunnerOptions& options);

// The executable `name` resolves to: itself if it contains '/', else the first executable
// $PATH/<name>; empty if none.
std::string FindExecutable(const std::string& name);

// Image files under `folder` (recursive), as paths relative to it, sorted.
std::vector<std::string> ListImageFiles(const std::string& folder);

}  // namespace vipcap
