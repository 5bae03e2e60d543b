// Evaluation metrics; see evaluation.h and docs/evaluation.md (what the 3DPW reference code
// does, line by line, and where this implementation had to choose).
#include "datasets/eval/evaluation.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/error.h"
#include "core/rotation.h"

namespace vipcap {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

bool Masked(const std::vector<bool>& mask, int f) {
  return !mask.empty() && !mask[static_cast<size_t>(f)];
}

bool AllFinite(const std::vector<Eigen::Matrix3d>& rotations) {
  for (const Eigen::Matrix3d& r : rotations) {
    if (!r.allFinite()) return false;
  }
  return true;
}

bool FrameFinite(const PoseSequence& s, int f) {
  if (!s.joints[f].allFinite()) return false;
  if (s.has_orientations() && !AllFinite(s.orientations[f])) return false;
  if (s.has_site_positions() && !s.site_positions[f].allFinite()) return false;
  if (s.has_site_orientations() && !AllFinite(s.site_orientations[f])) return false;
  return true;
}

double Mean(const std::vector<double>& v) {
  if (v.empty()) return kMetricNaN;
  double sum = 0.0;
  for (double x : v) sum += x;
  return sum / static_cast<double>(v.size());
}

void CheckIndices(const std::vector<int>& indices, int count, const char* what) {
  for (int i : indices) {
    VIPCAP_CHECK(i >= 0 && i < count, what, " index ", i, " is outside [0, ", count, ")");
  }
}

// Per-frame results of one used frame; aggregated into PoseMetrics (per sequence or pooled).
struct FrameRecord {
  int frame = 0;
  std::vector<double> joint_error_mm;     // J, root-aligned
  std::vector<double> pa_joint_error_mm;  // J, after similarity Procrustes
  bool has_orientations = false;
  std::vector<double> part_deg;           // orientation_joints
  std::vector<double> pa_part_deg;        // orientation_joints, after Procrustes rotation
  std::vector<double> segment_deg;        // sip_segments
  std::vector<double> sip_joint_deg;      // SipValidationJoints (if J allows)
  std::vector<double> position_cm;        // J, SIP position error
  bool has_sites = false;
  std::vector<double> site_position_cm;   // S
  bool has_site_orientations = false;
  std::vector<double> site_angle_deg;     // S
};

struct JitterSums {
  double prediction = 0.0;  // sum of |third difference| * fps^3 over windows and points
  double reference = 0.0;
  long long items = 0;      // windows * points
  int windows = 0;
};

struct SequenceData {
  FrameCounts counts;
  int num_joints = 0;
  std::vector<FrameRecord> records;
  JitterSums jitter;
};

// Third-difference sums over windows of 4 consecutive usable frames.
void AccumulateJitter(const PointSequence& points, const std::vector<bool>& usable, double fps,
                      double* sum, long long* items, int* windows) {
  const double fps3 = fps * fps * fps;
  const int n = static_cast<int>(points.size());
  for (int t = 0; t + 3 < n; ++t) {
    if (!usable[t] || !usable[t + 1] || !usable[t + 2] || !usable[t + 3]) continue;
    const RowMatrixX3d d = points[t + 3] - 3.0 * points[t + 2] + 3.0 * points[t + 1] - points[t];
    for (int k = 0; k < d.rows(); ++k) *sum += d.row(k).norm() * fps3;
    *items += d.rows();
    ++*windows;
  }
}

SequenceData ComputeSequence(const PoseSequence& pred, const PoseSequence& ref,
                             const EvaluationOptions& options) {
  SequenceData out;
  const std::vector<int> used = UsedFrames(pred, ref, &out.counts);
  const int num_joints = pred.num_joints();
  out.num_joints = num_joints;
  const int root = options.root_joint;
  VIPCAP_CHECK(num_joints == 0 || (root >= 0 && root < num_joints), "root_joint ", root,
               " is outside [0, ", num_joints, ")");
  if (num_joints > 0) CheckIndices(options.pck_joints, num_joints, "pck_joints");
  const bool orientations = pred.has_orientations() && ref.has_orientations();
  const bool sites = pred.has_site_positions() && ref.has_site_positions();
  const bool site_orientations = pred.has_site_orientations() && ref.has_site_orientations();
  std::vector<int> segments = options.sip_segments;
  if (segments.empty()) {
    for (int j = 0; j < num_joints; ++j) segments.push_back(j);
  }
  if (orientations) {
    CheckIndices(options.orientation_joints, num_joints, "orientation_joints");
    CheckIndices(segments, num_joints, "sip_segments");
  }
  const bool sip_joints = orientations && num_joints > SipValidationJoints().back();

  for (int f : used) {
    FrameRecord rec;
    rec.frame = f;
    // 3DPW compute_errors: root-align both, per-joint distance, then similarity Procrustes of
    // the root-aligned prediction onto the root-aligned reference.
    const RowMatrixX3d p = pred.joints[f].rowwise() - pred.joints[f].row(root);
    const RowMatrixX3d r = ref.joints[f].rowwise() - ref.joints[f].row(root);
    rec.joint_error_mm.resize(num_joints);
    for (int j = 0; j < num_joints; ++j) {
      rec.joint_error_mm[j] = (p.row(j) - r.row(j)).norm() * 1000.0;
    }
    const Similarity3 pa = AlignSimilarity(p, r, /*estimate_scale=*/true);
    const RowMatrixX3d p_pa = ApplySimilarity(pa, p);
    rec.pa_joint_error_mm.resize(num_joints);
    for (int j = 0; j < num_joints; ++j) {
      rec.pa_joint_error_mm[j] = (p_pa.row(j) - r.row(j)).norm() * 1000.0;
    }
    // SIP position error: all joints, root-aligned (as above) or as given.
    rec.position_cm.resize(num_joints);
    for (int j = 0; j < num_joints; ++j) {
      rec.position_cm[j] = options.sip_root_aligned
                               ? rec.joint_error_mm[j] / 10.0
                               : (pred.joints[f].row(j) - ref.joints[f].row(j)).norm() * 100.0;
    }
    if (orientations) {
      rec.has_orientations = true;
      const auto& ro_p = pred.orientations[f];
      const auto& ro_r = ref.orientations[f];
      for (int j : options.orientation_joints) {
        rec.part_deg.push_back(GeodesicAngle(ro_p[j], ro_r[j]) * kRadToDeg);
        rec.pa_part_deg.push_back(GeodesicAngle(pa.rotation * ro_p[j], ro_r[j]) * kRadToDeg);
      }
      for (int j : segments) rec.segment_deg.push_back(GeodesicAngle(ro_p[j], ro_r[j]) * kRadToDeg);
      if (sip_joints) {
        for (int j : SipValidationJoints()) {
          rec.sip_joint_deg.push_back(GeodesicAngle(ro_p[j], ro_r[j]) * kRadToDeg);
        }
      }
    }
    if (sites) {
      rec.has_sites = true;
      const RowMatrixX3d& sp = pred.site_positions[f];
      const RowMatrixX3d& sr = ref.site_positions[f];
      for (int k = 0; k < sp.rows(); ++k) {
        Eigen::RowVector3d d = sp.row(k) - sr.row(k);
        if (options.sip_root_aligned) d -= pred.joints[f].row(root) - ref.joints[f].row(root);
        rec.site_position_cm.push_back(d.norm() * 100.0);
      }
    }
    if (site_orientations) {
      rec.has_site_orientations = true;
      const auto& so_p = pred.site_orientations[f];
      const auto& so_r = ref.site_orientations[f];
      for (size_t k = 0; k < so_p.size(); ++k) {
        rec.site_angle_deg.push_back(GeodesicAngle(so_p[k], so_r[k]) * kRadToDeg);
      }
    }
    out.records.push_back(std::move(rec));
  }

  std::vector<bool> usable(pred.num_frames(), false);
  for (int f : used) usable[f] = true;
  long long items_ref = 0;
  int windows_ref = 0;
  const auto jitter_points = [&](const PoseSequence& s) {
    PointSequence points = s.joints;
    if (options.jitter_root_relative) {
      for (int f = 0; f < s.num_frames(); ++f) {
        if (usable[f]) points[f].rowwise() -= s.joints[f].row(root);
      }
    }
    return points;
  };
  AccumulateJitter(jitter_points(pred), usable, options.fps, &out.jitter.prediction,
                   &out.jitter.items, &out.jitter.windows);
  AccumulateJitter(jitter_points(ref), usable, options.fps, &out.jitter.reference, &items_ref,
                   &windows_ref);
  return out;
}

// Pooled mean over records of a vector member (every item weighs the same).
template <typename Get>
double PooledMean(const std::vector<const FrameRecord*>& records, Get get) {
  double sum = 0.0;
  long long n = 0;
  for (const FrameRecord* r : records) {
    for (double x : get(*r)) {
      sum += x;
      ++n;
    }
  }
  return n == 0 ? kMetricNaN : sum / static_cast<double>(n);
}

PoseMetrics Aggregate(const std::vector<const FrameRecord*>& records, const FrameCounts& counts,
                      const JitterSums& jitter, int num_joints, const EvaluationOptions& options,
                      bool per_frame) {
  PoseMetrics m;
  m.frames = counts;
  m.jitter_windows = jitter.windows;
  if (jitter.items > 0) {
    m.jitter_m_s3 = jitter.prediction / static_cast<double>(jitter.items);
    m.reference_jitter_m_s3 = jitter.reference / static_cast<double>(jitter.items);
  }
  if (records.empty()) return m;

  // 3DPW: mean over frames of the per-frame mean over the J joints (all frames have J joints,
  // so this is also the mean over all joint errors).
  std::vector<double> frame_mpjpe, frame_pa;
  for (const FrameRecord* r : records) {
    frame_mpjpe.push_back(Mean(r->joint_error_mm));
    frame_pa.push_back(Mean(r->pa_joint_error_mm));
  }
  m.mpjpe_mm = Mean(frame_mpjpe);
  m.pa_mpjpe_mm = Mean(frame_pa);
  m.joint_mpjpe_mm.assign(num_joints, 0.0);
  for (const FrameRecord* r : records) {
    for (int j = 0; j < num_joints; ++j) m.joint_mpjpe_mm[j] += r->joint_error_mm[j];
  }
  for (double& x : m.joint_mpjpe_mm) x /= static_cast<double>(records.size());

  // PCK / AUC on the pooled root-aligned errors of the PCK joints (same count per frame, so the
  // reference's mean-over-joints-then-over-frames equals the pooled fraction).
  std::vector<double> pck_errors;
  pck_errors.reserve(records.size() * options.pck_joints.size());
  for (const FrameRecord* r : records) {
    for (int j : options.pck_joints) pck_errors.push_back(r->joint_error_mm[j]);
  }
  if (!pck_errors.empty()) {
    m.pck_percent = PckFromErrors(pck_errors, options.pck_threshold_mm) * 100.0;
    m.auc = AucFromErrors(pck_errors, options.auc_max_mm, options.auc_step_mm);
  }

  std::vector<const FrameRecord*> with_orientations, with_sites, with_site_orientations;
  for (const FrameRecord* r : records) {
    if (r->has_orientations) with_orientations.push_back(r);
    if (r->has_sites) with_sites.push_back(r);
    if (r->has_site_orientations) with_site_orientations.push_back(r);
  }
  m.orientation_frames = static_cast<int>(with_orientations.size());
  m.site_frames = static_cast<int>(std::max(with_sites.size(), with_site_orientations.size()));
  // 3DPW joint_angle_error: mean over all (frame, part) pairs.
  // (NaN when orientation_joints is empty: PooledMean of nothing.)
  m.mpjae_deg = PooledMean(with_orientations, [](const FrameRecord& r) { return r.part_deg; });
  m.pa_mpjae_deg =
      PooledMean(with_orientations, [](const FrameRecord& r) { return r.pa_part_deg; });
  if (!with_orientations.empty() && !with_orientations[0]->part_deg.empty()) {
    const size_t parts = with_orientations[0]->part_deg.size();
    m.part_mpjae_deg.assign(parts, 0.0);
    for (const FrameRecord* r : with_orientations) {
      for (size_t k = 0; k < parts; ++k) m.part_mpjae_deg[k] += r->part_deg[k];
    }
    for (double& x : m.part_mpjae_deg) x /= static_cast<double>(with_orientations.size());
  }
  m.angular_error_deg =
      PooledMean(with_orientations, [](const FrameRecord& r) { return r.segment_deg; });
  m.sip_joint_angular_error_deg =
      PooledMean(with_orientations, [](const FrameRecord& r) { return r.sip_joint_deg; });
  m.position_error_cm = PooledMean(records, [](const FrameRecord& r) { return r.position_cm; });
  m.validation_position_error_cm =
      PooledMean(with_sites, [](const FrameRecord& r) { return r.site_position_cm; });
  m.validation_angular_error_deg =
      PooledMean(with_site_orientations, [](const FrameRecord& r) { return r.site_angle_deg; });

  if (per_frame) {
    for (size_t i = 0; i < records.size(); ++i) {
      m.frame_index.push_back(records[i]->frame);
      m.frame_mpjpe_mm.push_back(frame_mpjpe[i]);
      m.frame_pa_mpjpe_mm.push_back(frame_pa[i]);
      if (records[i]->has_orientations) m.frame_mpjae_deg.push_back(Mean(records[i]->part_deg));
    }
    if (m.frame_mpjae_deg.size() != records.size()) m.frame_mpjae_deg.clear();
  }
  return m;
}

std::vector<const FrameRecord*> Pointers(const std::vector<FrameRecord>& records) {
  std::vector<const FrameRecord*> out;
  out.reserve(records.size());
  for (const FrameRecord& r : records) out.push_back(&r);
  return out;
}

// ---- Camera helpers ----
Eigen::Vector3d SingularValuesOfCentred(const RowMatrixX3d& points) {
  const RowMatrixX3d centred = points.rowwise() - points.colwise().mean();
  return Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
}

// Rank < 2 (all points on a line, or one point), with a tolerance of a nanometre RMS plus
// 1e-9 relative.
bool CentresDegenerate(const RowMatrixX3d& points) {
  if (points.rows() < 3) return true;
  const Eigen::Vector3d sv = SingularValuesOfCentred(points);
  const double tol = 1e-9 * std::sqrt(static_cast<double>(points.rows())) + 1e-9 * sv(0);
  return sv(1) <= tol || sv(1) < kNearlyCollinearRatio * sv(0);
}

}  // namespace

// ---- Protocol constants ----------------------------------------------------------------------
const std::vector<int>& Pw3dPckJoints() {
  static const std::vector<int> joints = {1, 2, 4, 5, 7, 8, 16, 17, 18, 19, 20, 21};
  return joints;
}
const std::vector<int>& Pw3dOrientationJoints() {
  static const std::vector<int> joints = {0, 1, 2, 4, 5, 16, 17, 18, 19};
  return joints;
}
const std::vector<int>& SipValidationJoints() {
  static const std::vector<int> joints = {1, 2, 16, 17};
  return joints;
}

std::vector<bool> Pw3dValidFrames(const std::vector<bool>& campose_valid,
                                  const Eigen::MatrixXd& poses2d) {
  VIPCAP_CHECK(static_cast<Eigen::Index>(campose_valid.size()) == poses2d.rows(),
               "campose_valid has ", campose_valid.size(), " frames but poses2d has ",
               poses2d.rows(), " rows");
  std::vector<bool> valid(campose_valid.size());
  for (size_t f = 0; f < campose_valid.size(); ++f) {
    // The reference tests mean(|poses2d|) == 0; a NaN row is therefore "detected".
    const double mean_abs = poses2d.row(static_cast<Eigen::Index>(f)).cwiseAbs().mean();
    valid[f] = campose_valid[f] && !(mean_abs == 0.0);
  }
  return valid;
}

// ---- Geometry primitives ---------------------------------------------------------------------
RowMatrixX3d ApplySimilarity(const Similarity3& s, const RowMatrixX3d& points) {
  RowMatrixX3d out = s.scale * (points * s.rotation.transpose());
  out.rowwise() += s.translation.transpose();
  return out;
}

Similarity3 AlignSimilarity(const RowMatrixX3d& source, const RowMatrixX3d& target,
                            bool estimate_scale) {
  VIPCAP_CHECK(source.rows() >= 1 && source.rows() == target.rows(),
               "AlignSimilarity needs equal, non-zero row counts, got ", source.rows(), " and ",
               target.rows());
  VIPCAP_CHECK(source.allFinite() && target.allFinite(), "AlignSimilarity needs finite points");
  const Eigen::RowVector3d mu_s = source.colwise().mean();
  const Eigen::RowVector3d mu_t = target.colwise().mean();
  Similarity3 out;
  // 3DPW tests sum(|S1|) == 0 on the root-aligned prediction, i.e. every point equal; it then
  // puts every point at the target centroid with R = I.
  bool all_equal = true;
  for (Eigen::Index i = 1; i < source.rows() && all_equal; ++i) {
    all_equal = (source.row(i) - source.row(0)).cwiseAbs().sum() == 0.0;
  }
  const double var_s = (source.rowwise() - mu_s).squaredNorm();
  if (all_equal || !(var_s > 0.0)) {
    out.scale = estimate_scale ? 0.0 : 1.0;
    out.translation = (mu_t - out.scale * mu_s).transpose();
    return out;
  }
  return UmeyamaClosedForm(source.transpose(), target.transpose(),
                           estimate_scale ? ScaleMode::kEstimate : ScaleMode::kFixed);
}

double GeodesicAngle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  Eigen::Matrix3d m = a * b.transpose();
  if (!m.allFinite()) return kMetricNaN;
  if ((m.transpose() * m - Eigen::Matrix3d::Identity()).norm() > 1e-9 || m.determinant() <= 0.0) {
    m = ProjectToSO3(m);
  }
  return LogSO3(m).norm();
}

// ---- Pose sequences --------------------------------------------------------------------------
void PoseSequence::CheckShapes() const {
  const size_t n = joints.size();
  const Eigen::Index num_j = n == 0 ? 0 : joints[0].rows();
  for (size_t f = 0; f < n; ++f) {
    VIPCAP_CHECK(joints[f].rows() == num_j, "joints: frame ", f, " has ", joints[f].rows(),
                 " joints, frame 0 has ", num_j);
  }
  VIPCAP_CHECK(valid.empty() || valid.size() == n, "valid has ", valid.size(),
               " entries for ", n, " frames");
  if (!orientations.empty()) {
    VIPCAP_CHECK(orientations.size() == n, "orientations has ", orientations.size(),
                 " frames, joints has ", n);
    for (size_t f = 0; f < n; ++f) {
      VIPCAP_CHECK(static_cast<Eigen::Index>(orientations[f].size()) == num_j, "orientations: frame ",
                   f, " has ", orientations[f].size(), " rotations for ", num_j, " joints");
    }
  }
  if (!site_positions.empty()) {
    VIPCAP_CHECK(site_positions.size() == n, "site_positions has ", site_positions.size(),
                 " frames, joints has ", n);
    for (size_t f = 0; f < n; ++f) {
      VIPCAP_CHECK(site_positions[f].rows() == site_positions[0].rows(), "site_positions: frame ",
                   f, " has ", site_positions[f].rows(), " sites, frame 0 has ",
                   site_positions[0].rows());
    }
  }
  if (!site_orientations.empty()) {
    VIPCAP_CHECK(site_orientations.size() == n, "site_orientations has ",
                 site_orientations.size(), " frames, joints has ", n);
    for (size_t f = 0; f < n; ++f) {
      VIPCAP_CHECK(site_orientations[f].size() == site_orientations[0].size(),
                   "site_orientations: frame ", f, " has ", site_orientations[f].size(),
                   " sites, frame 0 has ", site_orientations[0].size());
    }
  }
}

PoseSequence TransformPoseSequence(const PoseSequence& sequence,
                                   const std::vector<Eigen::Isometry3d>& target_from_source) {
  sequence.CheckShapes();
  VIPCAP_CHECK(target_from_source.size() == sequence.joints.size(), "TransformPoseSequence: ",
               target_from_source.size(), " transforms for ", sequence.joints.size(), " frames");
  PoseSequence out = sequence;
  for (size_t f = 0; f < target_from_source.size(); ++f) {
    const Eigen::Matrix3d r = target_from_source[f].linear();
    const Eigen::RowVector3d t = target_from_source[f].translation().transpose();
    out.joints[f] = sequence.joints[f] * r.transpose();
    out.joints[f].rowwise() += t;
    if (out.has_orientations()) {
      for (Eigen::Matrix3d& q : out.orientations[f]) q = r * q;
    }
    if (out.has_site_positions()) {
      out.site_positions[f] = sequence.site_positions[f] * r.transpose();
      out.site_positions[f].rowwise() += t;
    }
    if (out.has_site_orientations()) {
      for (Eigen::Matrix3d& q : out.site_orientations[f]) q = r * q;
    }
  }
  return out;
}

FrameCounts& FrameCounts::operator+=(const FrameCounts& other) {
  total += other.total;
  masked += other.masked;
  nonfinite_prediction += other.nonfinite_prediction;
  nonfinite_reference += other.nonfinite_reference;
  used += other.used;
  return *this;
}

std::vector<int> UsedFrames(const PoseSequence& prediction, const PoseSequence& reference,
                            FrameCounts* counts) {
  prediction.CheckShapes();
  reference.CheckShapes();
  VIPCAP_CHECK(prediction.num_frames() == reference.num_frames(), "prediction has ",
               prediction.num_frames(), " frames, reference ", reference.num_frames());
  VIPCAP_CHECK(prediction.num_joints() == reference.num_joints(), "prediction has ",
               prediction.num_joints(), " joints, reference ", reference.num_joints());
  if (prediction.has_site_positions() && reference.has_site_positions()) {
    VIPCAP_CHECK(prediction.site_positions[0].rows() == reference.site_positions[0].rows(),
                 "prediction has ", prediction.site_positions[0].rows(), " sites, reference ",
                 reference.site_positions[0].rows());
  }
  if (prediction.has_site_orientations() && reference.has_site_orientations()) {
    VIPCAP_CHECK(prediction.site_orientations[0].size() == reference.site_orientations[0].size(),
                 "prediction has ", prediction.site_orientations[0].size(),
                 " site orientations, reference ", reference.site_orientations[0].size());
  }
  FrameCounts c;
  std::vector<int> used;
  for (int f = 0; f < prediction.num_frames(); ++f) {
    ++c.total;
    if (Masked(prediction.valid, f) || Masked(reference.valid, f)) {
      ++c.masked;
    } else if (!FrameFinite(prediction, f)) {
      ++c.nonfinite_prediction;
    } else if (!FrameFinite(reference, f)) {
      ++c.nonfinite_reference;
    } else {
      ++c.used;
      used.push_back(f);
    }
  }
  if (counts != nullptr) *counts = c;
  return used;
}

// ---- 3DPW metrics on one pair ----------------------------------------------------------------
namespace {
EvaluationOptions PositionsOnly() {
  EvaluationOptions o;
  o.pck_joints.clear();
  o.orientation_joints.clear();
  return o;
}
}  // namespace

// The single-metric functions switch off what they do not need (so a 3-joint test skeleton
// does not trip over the default 3DPW joint lists).
double Mpjpe(const PoseSequence& prediction, const PoseSequence& reference, int root_joint) {
  EvaluationOptions o = PositionsOnly();
  o.root_joint = root_joint;
  return EvaluatePoses(prediction, reference, o).mpjpe_mm;
}
double PaMpjpe(const PoseSequence& prediction, const PoseSequence& reference, int root_joint) {
  EvaluationOptions o = PositionsOnly();
  o.root_joint = root_joint;
  return EvaluatePoses(prediction, reference, o).pa_mpjpe_mm;
}
double Pck(const PoseSequence& prediction, const PoseSequence& reference, double threshold_mm,
           const std::vector<int>& joints, int root_joint) {
  EvaluationOptions o = PositionsOnly();
  o.root_joint = root_joint;
  o.pck_threshold_mm = threshold_mm;
  o.pck_joints = joints;
  return EvaluatePoses(prediction, reference, o).pck_percent;
}
double PckAuc(const PoseSequence& prediction, const PoseSequence& reference,
              const std::vector<int>& joints, int root_joint) {
  EvaluationOptions o = PositionsOnly();
  o.root_joint = root_joint;
  o.pck_joints = joints;
  return EvaluatePoses(prediction, reference, o).auc;
}
double Mpjae(const PoseSequence& prediction, const PoseSequence& reference,
             const std::vector<int>& parts) {
  EvaluationOptions o = PositionsOnly();
  o.orientation_joints = parts;
  return EvaluatePoses(prediction, reference, o).mpjae_deg;
}
double PaMpjae(const PoseSequence& prediction, const PoseSequence& reference,
               const std::vector<int>& parts, int root_joint) {
  EvaluationOptions o = PositionsOnly();
  o.root_joint = root_joint;
  o.orientation_joints = parts;
  return EvaluatePoses(prediction, reference, o).pa_mpjae_deg;
}

double PckFromErrors(const std::vector<double>& errors_mm, double threshold_mm) {
  if (errors_mm.empty()) return kMetricNaN;
  long long correct = 0;
  for (double e : errors_mm) correct += (e <= threshold_mm) ? 1 : 0;
  return static_cast<double>(correct) / static_cast<double>(errors_mm.size());
}

double AucFromErrors(const std::vector<double>& errors_mm, double max_mm, double step_mm) {
  VIPCAP_CHECK(step_mm > 0.0 && max_mm > step_mm, "AUC needs 0 < step (", step_mm,
               ") < max (", max_mm, ")");
  if (errors_mm.empty()) return kMetricNaN;
  // np.arange(0, max, step): ceil(max / step) values.
  const int count = static_cast<int>(std::ceil(max_mm / step_mm - 1e-12));
  std::vector<double> sorted = errors_mm;
  std::sort(sorted.begin(), sorted.end());
  const double n = static_cast<double>(sorted.size());
  std::vector<double> pck(count);
  for (int k = 0; k < count; ++k) {
    const double t = k * step_mm;
    pck[k] = static_cast<double>(std::upper_bound(sorted.begin(), sorted.end(), t) -
                                 sorted.begin()) / n;  // fraction <= t
  }
  const double t_last = (count - 1) * step_mm;
  double auc = 0.0;
  for (int k = 0; k + 1 < count; ++k) auc += 0.5 * (pck[k] + pck[k + 1]) * (step_mm / t_last);
  return auc;
}

// ---- SIP metrics and jitter ------------------------------------------------------------------
double SegmentAngularError(const RotationSequence& prediction, const RotationSequence& reference,
                           const std::vector<bool>& mask, const std::vector<int>& items,
                           int* skipped_frames) {
  VIPCAP_CHECK(prediction.size() == reference.size(), "prediction has ", prediction.size(),
               " frames, reference ", reference.size());
  VIPCAP_CHECK(mask.empty() || mask.size() == prediction.size(), "mask has ", mask.size(),
               " entries for ", prediction.size(), " frames");
  double sum = 0.0;
  long long n = 0;
  int skipped = 0;
  for (size_t f = 0; f < prediction.size(); ++f) {
    if (Masked(mask, static_cast<int>(f))) continue;
    const auto& p = prediction[f];
    const auto& r = reference[f];
    VIPCAP_CHECK(p.size() == r.size(), "frame ", f, ": ", p.size(), " predicted and ", r.size(),
                 " reference rotations");
    std::vector<int> k_list = items;
    if (k_list.empty()) {
      for (size_t k = 0; k < p.size(); ++k) k_list.push_back(static_cast<int>(k));
    }
    CheckIndices(k_list, static_cast<int>(p.size()), "items");
    bool finite = true;
    for (int k : k_list) finite = finite && p[k].allFinite() && r[k].allFinite();
    if (!finite) {
      ++skipped;
      continue;
    }
    for (int k : k_list) {
      sum += GeodesicAngle(p[k], r[k]) * kRadToDeg;
      ++n;
    }
  }
  if (skipped_frames != nullptr) *skipped_frames = skipped;
  return n == 0 ? kMetricNaN : sum / static_cast<double>(n);
}

double SitePositionError(const PointSequence& prediction, const PointSequence& reference,
                         const std::vector<bool>& mask,
                         const std::vector<Eigen::Vector3d>& prediction_origin,
                         const std::vector<Eigen::Vector3d>& reference_origin,
                         int* skipped_frames) {
  const size_t n_frames = prediction.size();
  VIPCAP_CHECK(reference.size() == n_frames, "prediction has ", n_frames, " frames, reference ",
               reference.size());
  VIPCAP_CHECK(mask.empty() || mask.size() == n_frames, "mask has ", mask.size(),
               " entries for ", n_frames, " frames");
  VIPCAP_CHECK(prediction_origin.empty() || prediction_origin.size() == n_frames,
               "prediction_origin has ", prediction_origin.size(), " entries for ", n_frames,
               " frames");
  VIPCAP_CHECK(reference_origin.empty() || reference_origin.size() == n_frames,
               "reference_origin has ", reference_origin.size(), " entries for ", n_frames,
               " frames");
  double sum = 0.0;
  long long n = 0;
  int skipped = 0;
  for (size_t f = 0; f < n_frames; ++f) {
    if (Masked(mask, static_cast<int>(f))) continue;
    VIPCAP_CHECK(prediction[f].rows() == reference[f].rows(), "frame ", f, ": ",
                 prediction[f].rows(), " predicted and ", reference[f].rows(), " reference sites");
    const Eigen::RowVector3d po = prediction_origin.empty()
                                      ? Eigen::RowVector3d::Zero()
                                      : Eigen::RowVector3d(prediction_origin[f].transpose());
    const Eigen::RowVector3d ro = reference_origin.empty()
                                      ? Eigen::RowVector3d::Zero()
                                      : Eigen::RowVector3d(reference_origin[f].transpose());
    if (!prediction[f].allFinite() || !reference[f].allFinite() || !po.allFinite() ||
        !ro.allFinite()) {
      ++skipped;
      continue;
    }
    for (Eigen::Index k = 0; k < prediction[f].rows(); ++k) {
      sum += ((prediction[f].row(k) - po) - (reference[f].row(k) - ro)).norm() * 100.0;
      ++n;
    }
  }
  if (skipped_frames != nullptr) *skipped_frames = skipped;
  return n == 0 ? kMetricNaN : sum / static_cast<double>(n);
}

double Jitter(const PointSequence& points, double fps, const std::vector<bool>& mask,
              int* windows) {
  VIPCAP_CHECK(fps > 0.0, "Jitter needs fps > 0, got ", fps);
  VIPCAP_CHECK(mask.empty() || mask.size() == points.size(), "mask has ", mask.size(),
               " entries for ", points.size(), " frames");
  std::vector<bool> usable(points.size());
  for (size_t f = 0; f < points.size(); ++f) {
    VIPCAP_CHECK(points[f].rows() == points[0].rows(), "frame ", f, " has ", points[f].rows(),
                 " points, frame 0 has ", points[0].rows());
    usable[f] = !Masked(mask, static_cast<int>(f)) && points[f].allFinite();
  }
  double sum = 0.0;
  long long items = 0;
  int w = 0;
  AccumulateJitter(points, usable, fps, &sum, &items, &w);
  if (windows != nullptr) *windows = w;
  return items == 0 ? kMetricNaN : sum / static_cast<double>(items);
}

// ---- Camera trajectory -----------------------------------------------------------------------
CameraTrajectoryMetrics CameraTrajectoryError(const CameraTrajectory& prediction,
                                              const CameraTrajectory& reference,
                                              bool estimate_scale) {
  const size_t n = prediction.world_from_camera.size();
  VIPCAP_CHECK(reference.world_from_camera.size() == n, "predicted camera has ", n,
               " poses, reference ", reference.world_from_camera.size());
  VIPCAP_CHECK(prediction.valid.empty() || prediction.valid.size() == n,
               "predicted camera valid has ", prediction.valid.size(), " entries for ", n);
  VIPCAP_CHECK(reference.valid.empty() || reference.valid.size() == n,
               "reference camera valid has ", reference.valid.size(), " entries for ", n);
  CameraTrajectoryMetrics out;
  std::vector<int> used;
  for (size_t f = 0; f < n; ++f) {
    const int fi = static_cast<int>(f);
    ++out.frames.total;
    if (Masked(prediction.valid, fi) || Masked(reference.valid, fi)) {
      ++out.frames.masked;
    } else if (!prediction.world_from_camera[f].matrix().allFinite()) {
      ++out.frames.nonfinite_prediction;
    } else if (!reference.world_from_camera[f].matrix().allFinite()) {
      ++out.frames.nonfinite_reference;
    } else {
      ++out.frames.used;
      used.push_back(fi);
    }
  }
  if (used.empty()) return out;
  const Eigen::Index m = static_cast<Eigen::Index>(used.size());
  RowMatrixX3d c_pred(m, 3), c_ref(m, 3);
  for (Eigen::Index i = 0; i < m; ++i) {
    c_pred.row(i) = prediction.world_from_camera[used[i]].translation().transpose();
    c_ref.row(i) = reference.world_from_camera[used[i]].translation().transpose();
  }
  Similarity3 s;
  out.degenerate_centres = CentresDegenerate(c_pred) || CentresDegenerate(c_ref);
  if (!out.degenerate_centres) {
    s = AlignSimilarity(c_pred, c_ref, estimate_scale);
  } else {
    // Rotation: chordal L2 mean of ref_world_from_pred_world estimates R_ref R_pred^T.
    Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
    for (int f : used) {
      sum += reference.world_from_camera[f].linear() *
             prediction.world_from_camera[f].linear().transpose();
    }
    s.rotation = ProjectToSO3(sum);
    const Eigen::RowVector3d mu_p = c_pred.colwise().mean();
    const Eigen::RowVector3d mu_r = c_ref.colwise().mean();
    const RowMatrixX3d xp = c_pred.rowwise() - mu_p;
    const RowMatrixX3d xr = c_ref.rowwise() - mu_r;
    const double var_p = xp.squaredNorm();
    s.scale = 1.0;
    if (estimate_scale && var_p > 1e-18 * static_cast<double>(m)) {
      s.scale = (xr.cwiseProduct(xp * s.rotation.transpose())).sum() / var_p;
    }
    s.translation = mu_r.transpose() - s.scale * (s.rotation * mu_p.transpose());
  }
  out.ok = true;
  out.reference_from_prediction = s;
  double sq = 0.0, sum_e = 0.0, sum_r = 0.0, sq_r = 0.0;
  for (Eigen::Index i = 0; i < m; ++i) {
    const int f = used[i];
    const double e = (s * c_pred.row(i).transpose() - c_ref.row(i).transpose()).norm();
    const double r = GeodesicAngle(s.rotation * prediction.world_from_camera[f].linear(),
                                   reference.world_from_camera[f].linear()) *
                     kRadToDeg;
    out.frame_index.push_back(f);
    out.position_error_m.push_back(e);
    out.rotation_error_deg.push_back(r);
    sq += e * e;
    sum_e += e;
    sum_r += r;
    sq_r += r * r;
  }
  const double dm = static_cast<double>(m);
  out.ate_rmse_m = std::sqrt(sq / dm);
  out.ate_mean_m = sum_e / dm;
  out.rotation_error_mean_deg = sum_r / dm;
  out.rotation_error_rmse_deg = std::sqrt(sq_r / dm);
  return out;
}

// ---- Whole evaluation ------------------------------------------------------------------------
bool EvaluationOptions::Check() const {
  if (!(fps > 0.0) || root_joint < 0 || !(pck_threshold_mm >= 0.0)) return false;
  if (!(auc_step_mm > 0.0) || !(auc_max_mm > auc_step_mm)) return false;
  for (const std::vector<int>* v : {&pck_joints, &orientation_joints, &sip_segments}) {
    for (int j : *v) {
      if (j < 0) return false;
    }
  }
  return true;
}

PoseMetrics EvaluatePoses(const PoseSequence& prediction, const PoseSequence& reference,
                          const EvaluationOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid EvaluationOptions");
  const SequenceData data = ComputeSequence(prediction, reference, options);
  return Aggregate(Pointers(data.records), data.counts, data.jitter, data.num_joints, options,
                   /*per_frame=*/true);
}

EvaluationReport EvaluateSequences(const std::vector<PersonSequence>& people,
                                   const std::vector<CameraSequence>& cameras,
                                   const EvaluationOptions& options) {
  VIPCAP_CHECK(options.Check(), "invalid EvaluationOptions");
  EvaluationReport report;
  report.options = options;
  std::vector<SequenceData> data;
  data.reserve(people.size());
  int num_joints = -1;
  for (const PersonSequence& person : people) {
    data.push_back(ComputeSequence(person.prediction, person.reference, options));
    const SequenceData& d = data.back();
    if (d.counts.total > 0) {
      VIPCAP_CHECK(num_joints < 0 || num_joints == d.num_joints, "sequence '", person.name,
                   "' has ", d.num_joints, " joints, earlier ones ", num_joints);
      num_joints = d.num_joints;
    }
    report.sequences.emplace_back(person.name,
                                  Aggregate(Pointers(d.records), d.counts, d.jitter,
                                            d.num_joints, options, /*per_frame=*/true));
  }
  // Pool: every used frame of every person, each weighing the same (3DPW concatenates).
  std::vector<const FrameRecord*> all;
  FrameCounts counts;
  JitterSums jitter;
  for (const SequenceData& d : data) {
    for (const FrameRecord& r : d.records) all.push_back(&r);
    counts += d.counts;
    jitter.prediction += d.jitter.prediction;
    jitter.reference += d.jitter.reference;
    jitter.items += d.jitter.items;
    jitter.windows += d.jitter.windows;
  }
  report.pooled = Aggregate(all, counts, jitter, std::max(num_joints, 0), options,
                            /*per_frame=*/false);

  std::vector<double> pos, rot;
  for (const CameraSequence& camera : cameras) {
    CameraTrajectoryMetrics c =
        CameraTrajectoryError(camera.prediction, camera.reference, options.estimate_camera_scale);
    report.camera_pooled.frames += c.frames;
    report.camera_pooled.degenerate_centres |= c.degenerate_centres;
    pos.insert(pos.end(), c.position_error_m.begin(), c.position_error_m.end());
    rot.insert(rot.end(), c.rotation_error_deg.begin(), c.rotation_error_deg.end());
    report.cameras.emplace_back(camera.name, std::move(c));
  }
  if (!pos.empty()) {
    CameraTrajectoryMetrics& p = report.camera_pooled;
    p.ok = true;
    double sq = 0.0, sq_r = 0.0;
    for (double e : pos) sq += e * e;
    for (double r : rot) sq_r += r * r;
    p.ate_rmse_m = std::sqrt(sq / static_cast<double>(pos.size()));
    p.ate_mean_m = Mean(pos);
    p.rotation_error_mean_deg = Mean(rot);
    p.rotation_error_rmse_deg = std::sqrt(sq_r / static_cast<double>(rot.size()));
  }
  return report;
}

// ---- JSON and table --------------------------------------------------------------------------
namespace {

nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

nlohmann::json NumArray(const std::vector<double>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(Num(x));
  return a;
}

nlohmann::json CountsJson(const FrameCounts& c) {
  return {{"total", c.total},
          {"masked", c.masked},
          {"nonfinite_prediction", c.nonfinite_prediction},
          {"nonfinite_reference", c.nonfinite_reference},
          {"used", c.used}};
}

nlohmann::json MetricsJson(const PoseMetrics& m, const EvaluationOptions& o, bool per_frame) {
  nlohmann::json j;
  j["frames"] = CountsJson(m.frames);
  j["orientation_frames"] = m.orientation_frames;
  j["site_frames"] = m.site_frames;
  nlohmann::json parts = nlohmann::json::object();
  for (size_t k = 0; k < m.part_mpjae_deg.size() && k < o.orientation_joints.size(); ++k) {
    parts[std::to_string(o.orientation_joints[k])] = Num(m.part_mpjae_deg[k]);
  }
  j["pw3d"] = {{"mpjpe_mm", Num(m.mpjpe_mm)},
               {"pa_mpjpe_mm", Num(m.pa_mpjpe_mm)},
               {"pck_percent", Num(m.pck_percent)},
               {"auc", Num(m.auc)},
               {"mpjae_deg", Num(m.mpjae_deg)},
               {"pa_mpjae_deg", Num(m.pa_mpjae_deg)},
               {"joint_mpjpe_mm", NumArray(m.joint_mpjpe_mm)},
               {"part_mpjae_deg", parts}};
  j["sip"] = {{"angular_error_deg", Num(m.angular_error_deg)},
              {"sip_joint_angular_error_deg", Num(m.sip_joint_angular_error_deg)},
              {"position_error_cm", Num(m.position_error_cm)},
              {"validation_angular_error_deg", Num(m.validation_angular_error_deg)},
              {"validation_position_error_cm", Num(m.validation_position_error_cm)}};
  j["temporal"] = {{"jitter_m_s3", Num(m.jitter_m_s3)},
                   {"reference_jitter_m_s3", Num(m.reference_jitter_m_s3)},
                   {"jitter_windows", m.jitter_windows}};
  if (per_frame && !m.frame_index.empty()) {
    j["per_frame"] = {{"frame_index", m.frame_index},
                      {"mpjpe_mm", NumArray(m.frame_mpjpe_mm)},
                      {"pa_mpjpe_mm", NumArray(m.frame_pa_mpjpe_mm)},
                      {"mpjae_deg", NumArray(m.frame_mpjae_deg)}};
  }
  return j;
}

nlohmann::json CameraJson(const CameraTrajectoryMetrics& c, bool with_transform, bool per_frame) {
  nlohmann::json j = {{"ok", c.ok},
                      {"degenerate_centres", c.degenerate_centres},
                      {"frames", CountsJson(c.frames)},
                      {"ate_rmse_m", Num(c.ate_rmse_m)},
                      {"ate_mean_m", Num(c.ate_mean_m)},
                      {"rotation_error_mean_deg", Num(c.rotation_error_mean_deg)},
                      {"rotation_error_rmse_deg", Num(c.rotation_error_rmse_deg)}};
  if (with_transform) {
    const Similarity3& s = c.reference_from_prediction;
    nlohmann::json rows = nlohmann::json::array();
    for (int r = 0; r < 3; ++r) {
      rows.push_back({s.rotation(r, 0), s.rotation(r, 1), s.rotation(r, 2)});
    }
    j["reference_from_prediction"] = {
        {"scale", s.scale},
        {"rotation", rows},
        {"translation_m", {s.translation(0), s.translation(1), s.translation(2)}}};
  }
  if (per_frame && !c.frame_index.empty()) {
    j["per_frame"] = {{"frame_index", c.frame_index},
                      {"position_error_m", NumArray(c.position_error_m)},
                      {"rotation_error_deg", NumArray(c.rotation_error_deg)}};
  }
  return j;
}

std::string Fmt(double v, int precision) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", precision, v);
  return buf;
}

std::string Pad(const std::string& s, size_t width, bool right = false) {
  if (s.size() >= width) return s;
  return right ? std::string(width - s.size(), ' ') + s : s + std::string(width - s.size(), ' ');
}

std::string CountsLine(const FrameCounts& c) {
  return StrCat(c.total, " total, ", c.used, " used, ", c.masked, " masked, ",
                c.nonfinite_prediction, " non-finite in prediction, ", c.nonfinite_reference,
                " non-finite in reference");
}

}  // namespace

UncertaintyCoverage CoverageOf(const std::vector<double>& predicted, const std::vector<double>& reference,
                               const std::vector<double>& std_m) {
  VIPCAP_CHECK(predicted.size() == reference.size() && predicted.size() == std_m.size(),
               "coverage: ", predicted.size(), " predicted, ", reference.size(), " reference, ",
               std_m.size(), " std values");
  UncertaintyCoverage c;
  std::vector<double> stds, errors;
  int within1 = 0, within2 = 0;
  for (size_t i = 0; i < std_m.size(); ++i) {
    const double s = std_m[i], e = std::abs(predicted[i] - reference[i]);
    if (!std::isfinite(s) || !(s > 0.0) || !std::isfinite(e)) continue;
    within1 += e <= s;
    within2 += e <= 2.0 * s;
    stds.push_back(s);
    errors.push_back(e);
  }
  c.samples = static_cast<int>(stds.size());
  if (c.samples == 0) return c;
  c.within_1sigma = static_cast<double>(within1) / c.samples;
  c.within_2sigma = static_cast<double>(within2) / c.samples;
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  c.median_std_mm = 1000.0 * median(stds);
  c.median_abs_error_mm = 1000.0 * median(errors);
  return c;
}

nlohmann::json EvaluationReport::ToJson(bool per_frame) const {
  const EvaluationOptions& o = options;
  nlohmann::json j;
  j["protocol"] = {{"root_joint", o.root_joint},
                   {"fps", o.fps},
                   {"pck_threshold_mm", o.pck_threshold_mm},
                   {"pck_joints", o.pck_joints},
                   {"auc_threshold_step_mm", o.auc_step_mm},
                   {"auc_threshold_stop_mm", o.auc_max_mm},  // exclusive, as np.arange
                   {"orientation_joints", o.orientation_joints},
                   {"sip_segments", o.sip_segments},
                   {"sip_root_aligned", o.sip_root_aligned},
                   {"jitter_root_relative", o.jitter_root_relative},
                   {"estimate_camera_scale", o.estimate_camera_scale},
                   {"pooling", "every used frame of every person-sequence weighs the same"}};
  j["pooled"] = MetricsJson(pooled, o, /*per_frame=*/false);
  nlohmann::json seqs = nlohmann::json::array();
  for (const auto& [name, m] : sequences) {
    nlohmann::json s = MetricsJson(m, o, per_frame);
    s["name"] = name;
    seqs.push_back(std::move(s));
  }
  j["sequences"] = std::move(seqs);
  nlohmann::json cams = nlohmann::json::array();
  for (const auto& [name, c] : cameras) {
    nlohmann::json s = CameraJson(c, /*with_transform=*/true, per_frame);
    s["name"] = name;
    cams.push_back(std::move(s));
  }
  j["camera"] = {{"pooled", CameraJson(camera_pooled, /*with_transform=*/false, false)},
                 {"sequences", std::move(cams)}};
  if (uncertainty.available()) {
    j["joint_std_coverage"] = {{"samples", uncertainty.samples},
                               {"within_1sigma", uncertainty.within_1sigma},
                               {"within_2sigma", uncertainty.within_2sigma},
                               {"expected_1sigma", 0.683}, {"expected_2sigma", 0.954},
                               {"median_std_mm", uncertainty.median_std_mm},
                               {"median_abs_error_mm", uncertainty.median_abs_error_mm}};
  }
  return j;
}

std::string EvaluationReport::FormatTable() const {
  const PoseMetrics& m = pooled;
  const EvaluationOptions& o = options;
  std::ostringstream out;
  out << "vipcap evaluation: " << sequences.size() << " person-sequence(s), " << cameras.size()
      << " camera trajectory(ies); frames pooled, each frame weighs the same\n";
  out << "frames: " << CountsLine(m.frames) << "\n";
  if (m.frames.nonfinite_prediction > 0) {
    out << "WARNING: " << m.frames.nonfinite_prediction
        << " unmasked frame(s) have NaN/inf in the prediction and were EXCLUDED from every "
           "metric\n";
  }
  if (m.frames.nonfinite_reference > 0) {
    out << "WARNING: " << m.frames.nonfinite_reference
        << " unmasked frame(s) have NaN/inf in the reference and were excluded\n";
  }
  const auto row = [&](const std::string& name, const std::string& value,
                       const std::string& unit, const std::string& note) {
    out << "  " << Pad(name, 50) << Pad(value, 10, true) << "  " << Pad(unit, 6) << "  " << note
        << "\n";
  };
  const std::string used = StrCat(m.frames.used, " frames");
  const std::string ofr = StrCat(m.orientation_frames, " frames");
  out << "\n  " << Pad("metric", 50) << Pad("value", 10, true) << "  " << Pad("unit", 6)
      << "  frames / notes\n";
  out << "3DPW protocol (root joint " << o.root_joint << ", per-frame similarity Procrustes)\n";
  row("MPJPE (all " + std::to_string(m.joint_mpjpe_mm.size()) + " joints)", Fmt(m.mpjpe_mm, 2),
      "mm", used);
  row("PA-MPJPE", Fmt(m.pa_mpjpe_mm, 2), "mm", used);
  row("PCK@" + Fmt(o.pck_threshold_mm, 0) + " mm (" + std::to_string(o.pck_joints.size()) +
          " joints)",
      Fmt(m.pck_percent, 2), "%", used);
  const int auc_last = static_cast<int>(std::ceil(o.auc_max_mm / o.auc_step_mm - 1e-12)) - 1;
  row("AUC (PCK over 0.." + Fmt(auc_last * o.auc_step_mm, 0) + " mm)", Fmt(m.auc, 4), "[0,1]",
      used);
  row("MPJAE (" + std::to_string(o.orientation_joints.size()) + " parts)", Fmt(m.mpjae_deg, 2),
      "deg", ofr);
  row("PA-MPJAE", Fmt(m.pa_mpjae_deg, 2), "deg", ofr);
  out << "SIP\n";
  const std::string segs = o.sip_segments.empty() ? std::string("all")
                                                  : std::to_string(o.sip_segments.size());
  row("segment angular error (" + segs + " segments)", Fmt(m.angular_error_deg, 2), "deg", ofr);
  row("SIP-joint angular error (hips, shoulders)", Fmt(m.sip_joint_angular_error_deg, 2), "deg",
      ofr);
  const std::string aligned = o.sip_root_aligned ? "root-aligned" : "global";
  row("joint position error (" + aligned + ")", Fmt(m.position_error_cm, 2), "cm", used);
  row("validation-sensor angular error", Fmt(m.validation_angular_error_deg, 2), "deg",
      StrCat(m.site_frames, " frames"));
  row("validation-sensor position error (" + aligned + ")",
      Fmt(m.validation_position_error_cm, 2), "cm", StrCat(m.site_frames, " frames"));
  out << "Temporal (" << Fmt(o.fps, 2) << " fps, all joints, "
      << (o.jitter_root_relative ? "root-relative" : "eval frame") << ")\n";
  row("jitter, prediction", Fmt(m.jitter_m_s3, 2), "m/s^3", StrCat(m.jitter_windows, " windows"));
  row("jitter, reference", Fmt(m.reference_jitter_m_s3, 2), "m/s^3",
      StrCat(m.jitter_windows, " windows"));
  if (!cameras.empty()) {
    const CameraTrajectoryMetrics& c = camera_pooled;
    out << "Camera (" << (o.estimate_camera_scale ? "Sim(3)" : "SE(3)")
        << "-aligned per sequence, pooled over frames)\n";
    const std::string cf = StrCat(c.frames.used, " frames");
    row("ATE RMSE", Fmt(c.ate_rmse_m, 4), "m", cf);
    row("ATE mean", Fmt(c.ate_mean_m, 4), "m", cf);
    row("rotation error (mean)", Fmt(c.rotation_error_mean_deg, 3), "deg", cf);
    row("rotation error (RMSE)", Fmt(c.rotation_error_rmse_deg, 3), "deg", cf);
  }
  if (uncertainty.available()) {
    const UncertaintyCoverage& u = uncertainty;
    out << "Uncertainty (vipcap_joint_std against the world-frame error, per joint, frame and axis)\n";
    const std::string n = StrCat(u.samples, " samples");
    row("errors within 1 sigma (68.3 % if calibrated)", Fmt(100.0 * u.within_1sigma, 1), "%", n);
    row("errors within 2 sigma (95.4 % if calibrated)", Fmt(100.0 * u.within_2sigma, 1), "%", n);
    row("median reported std", Fmt(u.median_std_mm, 2), "mm", n);
    row("median |error| per axis", Fmt(u.median_abs_error_mm, 2), "mm", n);
  }
  if (!sequences.empty()) {
    out << "\nper person-sequence\n  " << Pad("name", 32) << Pad("used", 7, true)
        << Pad("masked", 8, true) << Pad("nonfin", 8, true) << Pad("MPJPE", 9, true)
        << Pad("PA-MPJPE", 10, true) << Pad("PCK%", 8, true) << Pad("MPJAE", 8, true)
        << Pad("jitter", 10, true) << "\n";
    for (const auto& [name, s] : sequences) {
      out << "  " << Pad(name, 32) << Pad(std::to_string(s.frames.used), 7, true)
          << Pad(std::to_string(s.frames.masked), 8, true)
          << Pad(std::to_string(s.frames.nonfinite_prediction + s.frames.nonfinite_reference), 8,
                 true)
          << Pad(Fmt(s.mpjpe_mm, 2), 9, true) << Pad(Fmt(s.pa_mpjpe_mm, 2), 10, true)
          << Pad(Fmt(s.pck_percent, 1), 8, true) << Pad(Fmt(s.mpjae_deg, 2), 8, true)
          << Pad(Fmt(s.jitter_m_s3, 1), 10, true) << "\n";
    }
    out << "  (MPJPE, PA-MPJPE in mm; MPJAE in deg; jitter in m/s^3)\n";
  }
  if (!cameras.empty()) {
    out << "\nper camera\n  " << Pad("name", 32) << Pad("used", 7, true) << Pad("scale", 10, true)
        << Pad("ATE m", 10, true) << Pad("rot deg", 9, true) << "  notes\n";
    for (const auto& [name, c] : cameras) {
      out << "  " << Pad(name, 32) << Pad(std::to_string(c.frames.used), 7, true)
          << Pad(c.ok ? Fmt(c.reference_from_prediction.scale, 4) : "n/a", 10, true)
          << Pad(Fmt(c.ate_rmse_m, 4), 10, true) << Pad(Fmt(c.rotation_error_mean_deg, 3), 9, true)
          << "  " << (c.degenerate_centres ? "degenerate centres: rotation from orientations" : "")
          << "\n";
    }
  }
  return out.str();
}

CameraTrajectory CameraTrajectoryFromCamFromWorld(const std::vector<Eigen::Matrix4d>& cam_from_world,
                                                  const std::vector<bool>& valid) {
  CameraTrajectory t;
  for (const Eigen::Matrix4d& m : cam_from_world) {
    t.world_from_camera.push_back(Eigen::Isometry3d(m).inverse());
  }
  t.valid = valid;
  return t;
}

}  // namespace vipcap
