#include "body/surface_keypoints.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace vipcap {
namespace {

// The vertex of `part` (dominant joint) maximising score(p) among those with accept(p), or −1.
template <typename Accept, typename Score>
int PickVertex(const BodyModel& model, int part, const Accept& accept, const Score& score) {
  const RowMatrixX3d& T = model.data().v_template;
  int best = -1;
  double best_score = -std::numeric_limits<double>::infinity();
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (DominantJoint(model, v) != part) continue;
    const Eigen::Vector3d p = T.row(v).transpose();
    if (!accept(p)) continue;
    const double s = score(p);
    if (s > best_score) {
      best_score = s;
      best = v;
    }
  }
  return best;
}

struct PartBox {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
};

PartBox Box(const BodyModel& model, int part) {
  PartBox b;
  int n = 0;
  for (int v = 0; v < model.num_vertices(); ++v) {
    if (DominantJoint(model, v) != part) continue;
    const Eigen::Vector3d p = model.data().v_template.row(v).transpose();
    b.lo = b.lo.cwiseMin(p);
    b.hi = b.hi.cwiseMax(p);
    b.mean += p;
    ++n;
  }
  if (n > 0) b.mean /= n;
  return b;
}

}  // namespace

int DominantJoint(const BodyModel& model, int vertex) {
  int best = -1;
  double w = -1.0;
  for (const SkinInfluence& inf : model.influences(vertex)) {
    if (inf.weight > w) {
      w = inf.weight;
      best = inf.joint;
    }
  }
  return best;
}

int SurfaceKeypointFallbackJoint(const std::string& name) {
  if (name == "Nose" || name == "LEye" || name == "REye" || name == "LEar" || name == "REar") {
    return kHead;
  }
  if (name == "LHeel") return kLeftAnkle;
  if (name == "RHeel") return kRightAnkle;
  if (name == "LSmallToe") return kLeftFoot;
  if (name == "RSmallToe") return kRightFoot;
  return -1;
}

int SurfaceKeypointVertex(const BodyModel& model, const std::string& name) {
  const int part = SurfaceKeypointFallbackJoint(name);
  if (part < 0 || part >= model.num_joints()) return -1;  // not a surface keypoint; no such joint
  const RowMatrixX3d& J = model.joint_template();
  const double s = name[0] == 'L' ? 1.0 : -1.0;  // the body's left is +x
  if (name == "Nose" || name == "LEye" || name == "REye" || name == "LEar" || name == "REar") {
    const Eigen::Vector3d head = J.row(kHead).transpose();
    const PartBox head_box = Box(model, kHead);
    const double H = head_box.hi.y() - head.y();                    // head joint → crown (m)
    const double hw = std::max(head_box.hi.x(), -head_box.lo.x());  // half width (m)
    auto in_band = [&](const Eigen::Vector3d& p, double lo, double hi) {
      return p.y() >= head.y() + lo * H && p.y() <= head.y() + hi * H;
    };
    const auto forward = [](const Eigen::Vector3d& p) { return p.z(); };
    if (name == "Nose") {
      return PickVertex(
          model, kHead,
          [&](const Eigen::Vector3d& p) { return in_band(p, 0.15, 0.5) && std::abs(p.x()) < 0.15 * hw; },
          forward);
    }
    if (name == "LEye" || name == "REye") {
      return PickVertex(
          model, kHead,
          [&](const Eigen::Vector3d& p) {
            return in_band(p, 0.35, 0.6) && s * p.x() > 0.25 * hw && s * p.x() < 0.6 * hw;
          },
          forward);
    }
    return PickVertex(model, kHead, [&](const Eigen::Vector3d& p) { return in_band(p, 0.25, 0.55); },
                      [&](const Eigen::Vector3d& p) {
                        return s * p.x() - 0.5 * std::abs(p.z() - head_box.mean.z());
                      });
  }
  if (name == "LHeel" || name == "RHeel") {
    const int ankle = SurfaceKeypointFallbackJoint(name);
    const PartBox box = Box(model, ankle);
    return PickVertex(model, ankle, [](const Eigen::Vector3d&) { return true; },
                      [&](const Eigen::Vector3d& p) { return -p.z() - (p.y() - box.lo.y()); });
  }
  const int toe = SurfaceKeypointFallbackJoint(name);  // LSmallToe, RSmallToe
  const PartBox box = Box(model, toe);
  return PickVertex(model, toe, [](const Eigen::Vector3d&) { return true; },
                    [&](const Eigen::Vector3d& p) {
                      return p.z() + 0.6 * s * (p.x() - J(toe, 0)) - (p.y() - box.lo.y());
                    });
}

Eigen::Vector3d ShapedRestVertex(const BodyModel& model, int vertex,
                                 const std::vector<double>& betas) {
  VIPCAP_CHECK(vertex >= 0 && vertex < model.num_vertices(), "vertex ", vertex, " of ",
               model.num_vertices());
  VIPCAP_CHECK(static_cast<int>(betas.size()) <= model.num_betas(), "model '", model.name(),
               "' has ", model.num_betas(), " betas, got ", betas.size());
  const BodyModelData& d = model.data();
  Eigen::Vector3d v = d.v_template.row(vertex).transpose();
  for (int c = 0; c < 3; ++c) {
    for (int b = 0; b < static_cast<int>(betas.size()); ++b) {
      v[c] += d.shapedirs(3 * vertex + c, b) * betas[b];
    }
  }
  return v;
}

}  // namespace vipcap
