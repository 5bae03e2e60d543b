// The synthetic capture generator (`vipcap synth`): a complete capture folder
// (docs/capture-format.md) plus its ground truth, from a motion and a seed. docs/synthesis.md is
// the reference for every model below (frames, noise, occlusion, seeds, file layout).
//
// What is simulated, per wearer p and sensor s (IMU rate, sample k at t_k = k / imu_rate_hz):
//   global_from_bone(t)      = WorldFromJoint(bone_s) of the reference pose (body/lbs.h)
//   global_from_sensor(t)    = global_from_bone(t) · bone_from_sensor_s          (true, F^S)
//   inertial_from_sensor(t)  = global_from_inertial_sᵀ · Ry(δ_s(t))ᵀ · global_from_sensor(t)
//                              · Exp(n_k)                                         (reported)
//   acc_in_sensor(t)         = global_from_sensor(t)ᵀ · (p̈_s(t) − g_in_global) + b_s + e_k
//   gyro_in_sensor(t)        = ω_s(t) (body-frame rate of global_from_sensor) + b^ω_s + e^ω_k
// with global_from_inertial_s = YUpFromZUp() · Rz(ψ_s) (ψ_s a random heading per sensor, also in
// the clean profile: calibration must find it), δ_s(t) the heading drift (the `heading_drift`
// of datasets/formats/result.h: a correction about y_G applied on top of global_from_inertial),
// g_in_global = (0, −kSynthGravity, 0), p_s the site vertex (SkinVertex) and p̈ its central
// second difference at the IMU rate. The clean profile has n = e = b = δ = 0 and
// bone_from_sensor = I, so the files reproduce these relations to rounding.
//
// Everything is deterministic for a seed (SynthRandom below, not <random>'s distributions,
// whose algorithms differ between standard libraries), and every component draws from its own
// sub-seed derived from (seed, component, index): changing the number of bystanders or the
// video options does not change a wearer's betas or IMU noise.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "datasets/formats/board.h"
#include "datasets/formats/camera_yaml.h"
#include "datasets/formats/capture.h"
#include "datasets/formats/imu_csv.h"
#include "datasets/mocap/motion.h"
#include "datasets/formats/openpose.h"
#include "datasets/synth/render.h"
#include "datasets/formats/result.h"

namespace vipcap {

class BodyModel;

inline constexpr double kSynthGravity = 9.81;  // m/s²: g_in_global = (0, −9.81, 0)
inline constexpr const char* kSynthGenerator = "vipcap synth";  // reference/synth.json marker
inline constexpr const char* kSynthMarkerPath = "reference/synth.json";

// ---- Randomness ------------------------------------------------------------------------------

// Sub-seed of component `component` (a fixed id per kind of randomness, see synth.cc) and index
// `index` (person, sensor, frame, ...): SplitMix64 mixing of (seed, component, index).
uint64_t SynthSubSeed(uint64_t seed, uint64_t component, uint64_t index = 0);

// Portable random numbers: std::mt19937_64 (its output is fully specified by the standard) with
// our own transforms to uniform / normal, so a seed gives the same numbers with every standard
// library.
class SynthRandom {
 public:
  explicit SynthRandom(uint64_t seed);
  double Uniform();                              // [0, 1), 53 random bits
  double Uniform(double lo, double hi);          // [lo, hi)
  double Normal();                               // N(0, 1), Box–Muller (both values used)
  double Normal(double mean, double std) { return mean + std * Normal(); }
  bool Bernoulli(double p) { return Uniform() < p; }
  int UniformInt(int n);                         // {0, …, n − 1}, n ≥ 1
  Eigen::Vector3d UnitVector();                  // uniform on the sphere
  template <typename T>
  void Shuffle(std::vector<T>* items) {          // Fisher–Yates
    for (int i = static_cast<int>(items->size()) - 1; i > 0; --i) {
      std::swap((*items)[i], (*items)[UniformInt(i + 1)]);
    }
  }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// ---- Options ---------------------------------------------------------------------------------

// kForeign: realistic noise from a generator that does not share the solver's assumptions
// (sites off the landmarks, larger strap rotations, OpenPose-like keypoint offsets; see
// MakeNoiseProfile).
enum class SynthProfile { kClean, kRealistic, kHarsh, kForeign };
const char* SynthProfileName(SynthProfile profile);  // "clean" / "realistic" / "harsh" / "foreign"
bool ParseSynthProfile(const std::string& name, SynthProfile* profile);

// Every imperfection the generator can add. MakeNoiseProfile gives the three profiles; any field
// may be changed afterwards (name it "custom" then). All probabilities are in [0, 1].
struct NoiseProfile {
  std::string name = "custom";  // recorded in the capture description and reference/synth.json
  // -- IMU orientation (reported inertial_from_sensor)
  double orientation_noise_deg = 0.0;     // white noise, std per axis of n_k in F^S (deg)
  double heading_drift_deg = 0.0;         // stationary std of the Ornstein–Uhlenbeck drift δ (deg)
  double heading_drift_time_constant_s = 30.0;  // OU correlation time τ (s), > 0
  double heading_jump_rate_hz = 0.0;      // magnetic disturbances: jumps of δ per second/sensor
  double heading_jump_deg = 0.0;          // std of one jump (deg); it decays back with τ
  // A constant drift rate per sensor, r_s ~ N(0, this²) (deg/s), added to δ as r_s t: the
  // residual gyro bias about the vertical of magnetometer-free heading (a slow ramp, where the OU
  // part wanders). 0 in every profile.
  double heading_drift_rate_deg_per_s = 0.0;
  // -- Mounting
  double sensor_offset_deg = 0.0;         // bone_from_sensor angle ~ U(0.5, 1.5) × this (deg),
                                          // random axis; 0 = identity
  bool random_inertial_heading = true;    // ψ_s ~ U(−180°, 180°) per sensor (else ψ_s = 0)
  // -- Accelerometer (specific force in F^S)
  double acc_noise_mps2 = 0.0;            // white noise std per axis (m/s²)
  double acc_bias_mps2 = 0.0;             // constant bias per sensor, std per axis (m/s²)
  // -- Gyroscope (angular velocity in F^S)
  double gyro_noise_radps = 0.0;          // white noise std per axis (rad/s)
  double gyro_bias_radps = 0.0;           // constant bias per sensor, std per axis (rad/s)
  // -- Dropouts (samples written with NaN fields: valid = false when read)
  double dropout_rate_hz = 0.0;           // dropout starts per second per sensor
  double dropout_mean_samples = 1.0;      // mean length (samples, geometric), ≥ 1
  // -- 2D detections (OpenPose-like)
  double keypoint_noise_px = 0.0;         // Gaussian noise per coordinate (px)
  double keypoint_outlier_prob = 0.0;     // probability of a gross error per keypoint
  double keypoint_outlier_px = 0.0;       // std of a gross error per coordinate (px)
  double left_right_swap_prob = 0.0;      // per detected person and frame: left/right swapped
  double missed_joint_prob = 0.0;         // a visible keypoint is not detected: (0, 0, 0)
  double missed_frame_prob = 0.0;         // a frame's file has no people at all
  double confidence_min = 1.0;            // a good keypoint's confidence ~ U(min, max)
  double confidence_max = 1.0;            //   (clean: exactly 1)
  bool occlusion = false;                 // depth test of keypoints against all people's meshes
  double occlusion_margin_m = 0.06;       // another person's surface this much nearer occludes
  double self_occlusion_margin_m = 0.2;   // the own surface this much nearer occludes (a joint
                                          // lies inside its own body)
  double occluded_miss_prob = 0.0;        // an occluded keypoint is missed with this probability,
                                          // else detected poorly:
  double poor_confidence_max = 0.4;       // poor keypoint (occluded, outlier) conf ~ U(0.05, max)
  double occluded_noise_factor = 3.0;     // pixel noise × this for poorly detected keypoints
  int min_keypoints = 4;                  // a person with fewer detected keypoints is dropped
  // -- Foreign model: the generator departs from the solver's assumptions (all off — 0 / false
  //    — in clean, realistic and harsh; the foreign profile sets them). Each draws from its own
  //    sub-seed, so with these off every capture is bit-identical to one made without them.
  // Sensor site: each sensor's site moves from its landmark vertex (what capture.json declares
  // and the solver uses) to another vertex of the mesh whose rest-template distance from the
  // landmark is in [min, max] and whose dominant skinning joint is the landmark's (any vertex
  // in the band if none); one uniform pick per sensor. max = 0: the landmark itself.
  double sensor_site_offset_min_m = 0.0;  // m, ≥ 0
  double sensor_site_offset_max_m = 0.0;  // m, ≥ min, ≤ 0.2
  // Keypoints: keypoint k from SMPL joint j at p_j + R_j · (scale · SynthKeypointOffset(k) +
  // b_k), R_j = world_from_joint rotation, b_k ~ N(0, jitter²) per axis, one per person and
  // keypoint (constant over the take). The reference's poses2d stay the joint projections.
  double keypoint_offset_scale = 0.0;     // × the OpenPose-like table; 0 = keypoint at the joint
  double keypoint_offset_jitter_m = 0.0;  // std of b_k per axis (m)
  bool per_keypoint_noise = false;        // pixel noise std × SynthKeypointNoiseFactor(k)

  bool Check(std::string* problem = nullptr) const;
};

// The OpenPose-like offset of BODY_25 keypoint k from its SMPL joint, in the joint's frame
// (SMPL axes: x = the body's left, y = up, z = forward; m): hips 5 cm lower and 2.5 cm wider
// (MidHip 5 cm lower), neck 2 cm up and 1.5 cm forward, shoulders 2 cm outward, ankles 1.5 cm
// lower; zero for the other keypoints (and for those made from vertices).
Eigen::Vector3d SynthKeypointOffset(int body25_keypoint);
// Per-keypoint detector noise (× keypoint_noise_px with per_keypoint_noise): face 0.8, neck and
// shoulders 1.0, elbows and knees 1.2, ankles 1.3, wrists, MidHip, toes and heels 1.5, hips 1.8
// (OpenPose is least sure of the hips).
double SynthKeypointNoiseFactor(int body25_keypoint);

// clean: nothing (confidence 1, no occlusion test), identity bone_from_sensor, but random
// inertial headings. realistic: Xsens MTw / OpenPose order of magnitude. harsh: 2–3× realistic
// plus magnetic heading jumps and more left/right swaps. foreign: realistic noise with sites
// 3–6 cm off the landmarks, strap rotations U(0.5, 1.5) × 30°, the OpenPose-like keypoint
// offsets (scale 1, jitter 1 cm) and per-keypoint noise; random headings per sensor as in
// every profile. docs/synthesis.md lists the values.
NoiseProfile MakeNoiseProfile(SynthProfile profile);

struct SynthOptions {
  std::string motion = "builtin:walk";  // builtin:NAME, PATH.npz (AMASS) or PATH.bvh (CMU-like)
  int people = 1;                       // IMU wearers (capture.json persons), ≥ 1
  int bystanders = 0;                   // people without IMUs, in the video only, ≥ 0
  NoiseProfile noise = MakeNoiseProfile(SynthProfile::kRealistic);  // imperfections
  uint64_t seed = 1;                    // everything random derives from it
  double seconds = 0.0;                 // capture length (s); 0 = the whole file motion, or
                                        // kSynthDefaultBuiltinSeconds for builtin:NAME
  double imu_rate_hz = 60.0;            // IMU sample rate (Hz)
  bool validation_sensors = true;       // 4 extra sensors (upper arms, thighs), role validation
  bool gyro = true;                     // write the gx, gy, gz columns
  // -- Calibration routine at the start of every wearer's motion (capture.json calibration)
  double calibration_still_s = 0.0;     // a still T-pose this long (s); 0 = no routine (`vipcap
                                        // synth` and the demo: 1 s)
  double calibration_blend_s = 1.0;     // then a smooth blend into the motion's first frame (s)
  bool shared_inertial_heading = false; // one inertial heading per wearer (magnetometer-synced
                                        // suits; capture.json heading "shared"), each sensor
                                        // within shared_heading_spread_deg; else independent
                                        // headings (heading "video")
  double shared_heading_spread_deg = 2.0;  // std of each sensor's deviation from it (deg)
  // -- People
  double person_spacing_m = 1.2;        // wearers side by side, this far apart (m)
  double person_time_offset_s = 0.5;    // wearer p starts p × this into the motion (s), ≥ 0
  double betas_std = 0.5;               // betas ~ N(0, std²) per coefficient, clipped to ±3 std
  // -- Video (all of it off with video = false: an IMU-only capture)
  bool video = true;                    // video frames, camera, board and detections
  double video_rate_hz = 30.0;          // frame rate (Hz)
  double video_time_offset_s = 0.1;     // IMU-clock time of video frame 0 (s), ≥ 0
  int image_width = 320;                // px
  int image_height = 240;               // px
  double focal_px = 0.0;                // fx = fy (px); 0 = 0.9375 × image_width (56° wide)
  KeypointFormat keypoint_format = KeypointFormat::kBody25;  // detections layout
  // -- Camera path (hand-held, 3DPW style)
  double camera_distance_m = 2.6;       // mean horizontal distance to the subjects' centre (m);
                                        // raised automatically so every wearer fits the view
  double camera_distance_variation_m = 0.4;  // slow variation amplitude of that distance (m)
  double camera_height_m = 1.5;         // mean height above the floor (m)
  double camera_arc_deg = 60.0;         // half-amplitude of the sweep around the subjects (deg)
  double camera_arc_period_s = 24.0;    // period of one sweep there and back (s), > 0
  double camera_jitter_deg = 1.0;       // hand-held wobble, std of pan, tilt and roll (deg)
  // -- AprilTag boards (tag36h11 panels on stands behind the subjects)
  double tag_size_m = 0.2;              // outer black square edge (m)
  int board_rows = 2;                   // tags per panel column
  int board_cols = 3;                   // tags per panel row
  double board_distance_m = 1.6;        // panels this far behind the subjects' path (m)
  // -- Rendering
  int render_supersample = 2;           // per-axis supersampling (RenderOptions)
  int scene_texture_pixels = 0;         // ground/wall texture size (px); 0 = by room size
                                        // (1024–2048)

  bool Check(std::string* problem = nullptr) const;
};

inline constexpr double kSynthDefaultBuiltinSeconds = 10.0;

// ---- The synthesised capture in memory ---------------------------------------------------------

// One sensor of the default layout: name (CSV `sensor`), site landmark, bone (SMPL joint name).
struct SynthSensorSpec {
  std::string name;
  std::string site;   // body/body_model.h landmarks
  int bone = -1;      // SMPL joint whose frame the sensor follows
  SensorRole role = SensorRole::kTracking;
};
// The six SIP sites (left/right wrist on the forearm → elbow joint, left/right shin → knee,
// head → head, back → pelvis) and, with validation, left/right upper arm → shoulder and
// left/right thigh → hip (TNT15's four validation sensors).
std::vector<SynthSensorSpec> SynthSensorLayout(bool validation_sensors);

struct SynthSensor {
  SynthSensorSpec spec;
  int site_vertex = -1;                      // model.Landmark(spec.site), or the vertex it
                                             // moved to (noise.sensor_site_offset_*)
  Eigen::Matrix3d global_from_inertial;      // YUpFromZUp() · Rz(ψ)
  Eigen::Matrix3d bone_from_sensor;          // mounting (identity in clean)
  Eigen::Vector3d acc_bias_in_sensor = Eigen::Vector3d::Zero();   // m/s²
  Eigen::Vector3d gyro_bias_in_sensor = Eigen::Vector3d::Zero();  // rad/s
  std::vector<double> heading_drift;         // δ at each IMU sample (rad)
  std::vector<Eigen::Vector3d> site_in_world;  // true site position at each IMU sample (m)
  int num_dropouts = 0;                      // dropout events
};

struct SynthPerson {
  std::string id;                  // "person0", ...
  Eigen::VectorXd betas;           // 10 coefficients of the built-in model
  Motion motion;                   // at the IMU rate, M frames, world frame (y up, floor y = 0)
  PoseMatrix video_poses;          // at the video frames (N × 72)
  RowMatrixX3d video_trans;        // N × 3
  std::vector<SynthSensor> sensors;
  ImuRecording imu;                // what imu/<id>.csv holds
};

struct SynthBystander {
  Eigen::VectorXd betas;
  PoseMatrix video_poses;          // N × 72
  RowMatrixX3d video_trans;        // N × 3
  std::vector<Pw3dKeypoints> poses2d;  // N clean COCO-18 projections (as the wearers' poses2d)
};

// What the generator did, for logs and tests.
struct SynthStats {
  int imu_samples = 0;             // per sensor
  int dropout_events = 0;          // over all sensors
  int masked_samples = 0;          // over all sensors
  int video_frames = 0;
  int missed_frames = 0;           // frames written with no people
  int keypoints_in_view = 0;       // keypoints inside the image, in frames not missed whole
  int keypoints_missed = 0;        // of those, dropped at random (missed_joint_prob)
  int keypoints_occluded = 0;      // of those, occluded (then missed or poorly detected)
  int people_dropped = 0;          // person-frames with < min_keypoints keypoints
  std::string Summary() const;     // one line
};

struct SynthCapture {
  SynthOptions options;
  double duration_s = 0.0;                  // capture length on the IMU clock (s)
  double routine_s = 0.0;                   // the calibration routine's length at the start (s)
  std::vector<SynthPerson> persons;
  std::vector<SynthBystander> bystanders;   // empty without video
  // Video (empty without options.video).
  std::vector<double> video_times;          // IMU-clock time of each frame (s)
  CameraIntrinsics intrinsics;
  std::vector<Eigen::Matrix4d> cam_from_world;
  Board board;                              // tag corners in WORLD coordinates
  std::vector<FrameDetections> detections;  // per frame, people in random order
  double room_half_size_m = 6.0;            // ground half size used for the rendered scene (m)
  // The reference (reference/result.npz) and the manifest (folder left empty).
  Result reference;
  Capture manifest;
  SynthStats stats;

  int num_video_frames() const { return static_cast<int>(video_times.size()); }
};

// Synthesises everything except the rendered images (no file is written). Throws InputError
// for a bad motion spec or an unreadable/too short motion file, Error for invalid options.
SynthCapture SynthesizeCapture(const SynthOptions& options);

// The rendered environment (ground, walls, the boards) and one frame with every person (wearers
// and bystanders) as a PNG image.
Scene MakeSynthScene(const SynthCapture& capture);
std::vector<uint8_t> RenderSynthFramePng(const SynthCapture& capture, const Scene& scene,
                                         int frame);

enum class SynthOverwrite {
  kRefuse,            // `folder` must not exist or be empty
  kReplacePrevious,   // may replace the files a previous synth run listed in its marker
};

// Writes the capture folder (docs/synthesis.md, "Files"): reference/synth.json (the marker,
// first), imu/*.csv, video/%06d.png (rendered), detections/%06d_keypoints.json, camera.yaml,
// board.json, reference/result.npz, reference/bystanders.npz, capture.json (last). Refuses a
// non-empty folder (InputError) unless kReplacePrevious and it holds a previous synth output,
// whose listed files are then removed first (no other file is touched). Progress on stderr
// ("[synth] frame x/N") unless quiet.
void WriteSynthCapture(const SynthCapture& capture, const std::string& folder,
                       SynthOverwrite overwrite = SynthOverwrite::kRefuse, bool quiet = true);

// ---- Building blocks (exposed for tests and other generators) --------------------------------

// The body-keypoint source of each OpenPose keypoint: an SMPL joint (KeypointToSmplJoint) or,
// for the nose, eyes, ears, small toes and heels, a vertex of the built-in mesh picked by
// geometric rules on the rest mesh (docs/synthesis.md).
struct KeypointSource {
  int joint = -1;   // SMPL joint, or −1
  int vertex = -1;  // vertex id when joint < 0
};
std::vector<KeypointSource> SynthKeypointSources(const BodyModel& model, KeypointFormat format);

// Keypoints of one posed body in the world (K × 3), from its joints (J × 3) and vertices (the
// ones the sources need; V × 3 or empty when every source is a joint).
RowMatrixX3d KeypointsInWorld(const std::vector<KeypointSource>& sources,
                              const RowMatrixX3d& joints, const RowMatrixX3d& vertices);

// Pinhole projection K · (R X + t) / z without distortion; false if z ≤ near_m.
bool ProjectSynthPoint(const Eigen::Matrix3d& camera_matrix, const Eigen::Matrix4d& cam_from_world,
                       const Eigen::Vector3d& x_in_world, Eigen::Vector2d* pixel,
                       double near_m = 0.05);

// The pose of a motion sampled at IMU rate at time t (s): the exact sample when t · fps is an
// integer to 1e-9, else slerp (per joint) / lerp (translation) of the two neighbours, clamped to
// the motion's time span.
void SampleMotion(const Motion& motion, double t, double* pose72, Eigen::Vector3d* trans);

}  // namespace vipcap
