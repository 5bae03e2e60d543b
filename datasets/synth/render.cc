#include "datasets/synth/render.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/error.h"
#include "datasets/synth/apriltag_image.h"

namespace vipcap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// OpenCV's distortion model, padded to 14 coefficients:
// k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 τx τy.
struct Coefficients {
  std::array<double, 14> c{};
  bool zero = true;
};

Coefficients PadDistortion(const Eigen::VectorXd& d) {
  const int n = static_cast<int>(d.size());
  if (n != 0 && n != 4 && n != 5 && n != 8 && n != 12 && n != 14) {
    throw Error(StrCat("distortion must have 4, 5, 8, 12 or 14 coefficients, got ", n));
  }
  Coefficients out;
  for (int i = 0; i < n; ++i) {
    out.c[i] = d[i];
    if (d[i] != 0.0) out.zero = false;
  }
  if (out.c[12] != 0.0 || out.c[13] != 0.0) {
    throw Error(StrCat("rendering with tilted-sensor distortion (tau_x = ", out.c[12],
                       ", tau_y = ", out.c[13], ") is not supported"));
  }
  return out;
}

Eigen::Vector2d Distort(const Coefficients& k, double x, double y) {
  const auto& c = k.c;
  const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
  const double radial = (1 + c[0] * r2 + c[1] * r4 + c[4] * r6) / (1 + c[5] * r2 + c[6] * r4 + c[7] * r6);
  return {x * radial + 2 * c[2] * x * y + c[3] * (r2 + 2 * x * x) + c[8] * r2 + c[9] * r4,
          y * radial + c[2] * (r2 + 2 * y * y) + 2 * c[3] * x * y + c[10] * r2 + c[11] * r4};
}

// Solves Distort(x) = target by Newton's method (central-difference Jacobian). False if it does
// not converge or lands where the model folds over (Jacobian determinant ≤ 0).
bool Undistort(const Coefficients& k, const Eigen::Vector2d& target, Eigen::Vector2d* out) {
  Eigen::Vector2d x = target;
  const double h = 1e-7;
  for (int iter = 0; iter < 30; ++iter) {
    const Eigen::Vector2d f = Distort(k, x[0], x[1]) - target;
    Eigen::Matrix2d j;
    j.col(0) = (Distort(k, x[0] + h, x[1]) - Distort(k, x[0] - h, x[1])) / (2 * h);
    j.col(1) = (Distort(k, x[0], x[1] + h) - Distort(k, x[0], x[1] - h)) / (2 * h);
    const double det = j.determinant();
    if (!(det > 1e-6)) return false;
    if (f.norm() < 1e-13) {
      *out = x;
      return true;
    }
    Eigen::Vector2d step = j.inverse() * f;
    // Damp very large steps (far from the solution of a strong model).
    const double max_step = 0.5 * (1.0 + x.norm());
    if (step.norm() > max_step) step *= max_step / step.norm();
    x -= step;
    if (!x.allFinite() || x.norm() > 1e3) return false;
  }
  const Eigen::Vector2d f = Distort(k, x[0], x[1]) - target;
  if (f.norm() < 1e-9) {
    *out = x;
    return true;
  }
  return false;
}

// ---------------------------------------------------------------------------------------------
// Textures.

void CheckTexture(const cv::Mat& t, const char* what) {
  if (t.empty()) throw Error(StrCat(what, ": empty texture"));
  if (t.type() != CV_8UC1 && t.type() != CV_8UC3) {
    throw Error(StrCat(what, ": texture must be CV_8UC1 or CV_8UC3, got type ", t.type()));
  }
}

std::vector<cv::Mat> MakeMipmaps(const cv::Mat& texture) {
  std::vector<cv::Mat> levels{texture};
  while (levels.back().cols > 1 || levels.back().rows > 1) {
    const cv::Mat& prev = levels.back();
    cv::Mat next;
    // INTER_AREA averages exactly the texels each coarser texel covers: both levels span the
    // same [0, 1]² in (s, t), so the texel-centre convention holds at every level.
    cv::resize(prev, next, cv::Size(std::max(1, (prev.cols + 1) / 2), std::max(1, (prev.rows + 1) / 2)),
               0, 0, cv::INTER_AREA);
    levels.push_back(next);
  }
  return levels;
}

// Bilinear sample at texel coordinates (x, y) (texel centres at integers), clamped to the edge.
inline void Bilinear(const cv::Mat& m, double x, double y, float* bgr) {
  const int cols = m.cols, rows = m.rows;
  x = std::min(std::max(x, 0.0), cols - 1.0);
  y = std::min(std::max(y, 0.0), rows - 1.0);
  const int x0 = std::min(static_cast<int>(x), cols - 1), y0 = std::min(static_cast<int>(y), rows - 1);
  const int x1 = std::min(x0 + 1, cols - 1), y1 = std::min(y0 + 1, rows - 1);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy), w10 = (1 - fx) * fy, w11 = fx * fy;
  const uint8_t* r0 = m.ptr<uint8_t>(y0);
  const uint8_t* r1 = m.ptr<uint8_t>(y1);
  if (m.channels() == 1) {
    const float v = w00 * r0[x0] + w01 * r0[x1] + w10 * r1[x0] + w11 * r1[x1];
    bgr[0] = bgr[1] = bgr[2] = v;
  } else {
    for (int c = 0; c < 3; ++c) {
      bgr[c] = w00 * r0[3 * x0 + c] + w01 * r0[3 * x1 + c] + w10 * r1[3 * x0 + c] + w11 * r1[3 * x1 + c];
    }
  }
}

inline void SampleLevel(const cv::Mat& m, double s, double t, float* bgr) {
  Bilinear(m, s * m.cols - 0.5, t * m.rows - 0.5, bgr);
}

// Trilinear sample at level-of-detail `lod` (0 = full resolution).
inline void SampleLod(const std::vector<cv::Mat>& mips, double s, double t, double lod, float* bgr) {
  const int last = static_cast<int>(mips.size()) - 1;
  if (lod <= 0) return SampleLevel(mips[0], s, t, bgr);
  if (lod >= last) return SampleLevel(mips[last], s, t, bgr);
  const int l0 = static_cast<int>(lod);
  const float f = static_cast<float>(lod - l0);
  if (f < 1.0f / 64) return SampleLevel(mips[l0], s, t, bgr);  // within 1/64 of a level
  if (f > 63.0f / 64) return SampleLevel(mips[l0 + 1], s, t, bgr);
  float a[3], b[3];
  SampleLevel(mips[l0], s, t, a);
  SampleLevel(mips[l0 + 1], s, t, b);
  for (int c = 0; c < 3; ++c) bgr[c] = (1 - f) * a[c] + f * b[c];
}

constexpr int kMaxAnisotropy = 8;

// Anisotropic filtered sample: the pixel's footprint in (s, t) has the edge vectors
// (dsdx, dtdx) and (dsdy, dtdy); up to kMaxAnisotropy trilinear probes along the longer one at
// the level of detail of its length / probes.
void SampleFiltered(const std::vector<cv::Mat>& mips, double s, double t, double dsdx, double dtdx,
                    double dsdy, double dtdy, float* bgr) {
  const double cols = mips[0].cols, rows = mips[0].rows;
  const double ax = dsdx * cols, bx = dtdx * rows, ay = dsdy * cols, by = dtdy * rows;
  const double lx = std::sqrt(ax * ax + bx * bx), ly = std::sqrt(ay * ay + by * by);
  double major = lx, minor = ly, ms = dsdx, mt = dtdx;
  if (ly > lx) {
    major = ly;
    minor = lx;
    ms = dsdy;
    mt = dtdy;
  }
  int n = 1;
  if (major > 1.0) {
    n = static_cast<int>(std::ceil(major / std::max(minor, 1e-6)));
    n = std::min(std::max(n, 1), kMaxAnisotropy);
  }
  const double footprint = major / n;
  const double lod = footprint > 1.0 ? std::log2(footprint) : 0.0;
  if (n == 1) return SampleLod(mips, s, t, lod, bgr);
  float sum[3] = {0, 0, 0}, one[3];
  for (int k = 0; k < n; ++k) {
    const double o = (k + 0.5) / n - 0.5;
    SampleLod(mips, s + o * ms, t + o * mt, lod, one);
    for (int c = 0; c < 3; ++c) sum[c] += one[c];
  }
  for (int c = 0; c < 3; ++c) bgr[c] = sum[c] / n;
}

// ---------------------------------------------------------------------------------------------
// The pinhole core: renders at K (already at the output resolution of this pass) into CV_32FC3.

struct PinholeCamera {
  Eigen::Matrix3d K;
  int width = 0, height = 0;
  Eigen::Matrix3d R;  // cam_from_world rotation
  Eigen::Vector3d t;
};

struct PreparedQuad {
  const TexturedQuad* quad = nullptr;
  const std::vector<cv::Mat>* mips = nullptr;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();  // pixel (x, y, 1) → (s/z, t/z, 1/z)
  bool front = true;
  float bias = 1.0f;  // multiplies 1/z in the depth test
};

// Sutherland–Hodgman clip of a camera-frame polygon against z ≥ near, then projection bbox.
bool ProjectedBox(const std::vector<Eigen::Vector3d>& poly, const PinholeCamera& cam, double near,
                  int* x0, int* x1, int* y0, int* y1) {
  std::vector<Eigen::Vector3d> clipped;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector3d& a = poly[i];
    const Eigen::Vector3d& b = poly[(i + 1) % poly.size()];
    const bool ain = a.z() >= near, bin = b.z() >= near;
    if (ain) clipped.push_back(a);
    if (ain != bin) clipped.push_back(a + (b - a) * ((near - a.z()) / (b.z() - a.z())));
  }
  if (clipped.empty()) return false;
  double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
  for (const Eigen::Vector3d& p : clipped) {
    const Eigen::Vector3d q = cam.K * p;
    const double u = q.x() / q.z(), v = q.y() / q.z();
    umin = std::min(umin, u);
    umax = std::max(umax, u);
    vmin = std::min(vmin, v);
    vmax = std::max(vmax, v);
  }
  *x0 = static_cast<int>(std::max(0.0, std::floor(umin)));
  *y0 = static_cast<int>(std::max(0.0, std::floor(vmin)));
  *x1 = static_cast<int>(std::min(cam.width - 1.0, std::ceil(umax)));
  *y1 = static_cast<int>(std::min(cam.height - 1.0, std::ceil(vmax)));
  return *x0 <= *x1 && *y0 <= *y1;
}

// The depth buffer: per pixel the nearest surface's biased 1/z (0 = nothing) and its id (a quad
// index, or num_quads + a mesh face index; -1 = sky).
struct DepthBuffer {
  DepthBuffer(int w, int h) : W(w), H(h), zbuf(static_cast<size_t>(w) * h, 0.0f),
                              ids(static_cast<size_t>(w) * h, -1) {}
  int W, H;
  std::vector<float> zbuf;
  std::vector<int> ids;
};

// --- Quads: ray–plane intersection per pixel through the pixel → (s, t) homography.
std::vector<PreparedQuad> RasterizeQuads(const Scene& scene, const std::vector<std::vector<cv::Mat>>& local_mips,
                                         const PinholeCamera& cam, const RenderOptions& options,
                                         DepthBuffer* buffer) {
  const int W = buffer->W;
  std::vector<float>& zbuf = buffer->zbuf;
  std::vector<int>& ids = buffer->ids;
  const double near = options.near_m;
  const float max_inv_z = static_cast<float>(1.0 / near);
  std::vector<PreparedQuad> quads;
  quads.reserve(scene.quads.size());
  for (size_t qi = 0; qi < scene.quads.size(); ++qi) {
    const TexturedQuad& q = scene.quads[qi];
    PreparedQuad p;
    p.quad = &q;
    p.mips = local_mips[qi].empty() ? &q.mipmaps : &local_mips[qi];
    p.bias = static_cast<float>(1.0 + kLayerDepthBias * q.layer);
    const Eigen::Vector3d o = cam.R * q.origin + cam.t, u = cam.R * q.u_axis, v = cam.R * q.v_axis;
    Eigen::Matrix3d M;
    M << u, v, o;
    const Eigen::Matrix3d Hf = cam.K * M;
    if (std::abs(Hf.determinant()) < 1e-12 * std::max(1.0, Hf.norm() * Hf.norm() * Hf.norm())) {
      quads.push_back(p);  // edge-on: invisible
      continue;
    }
    p.H = Hf.inverse();
    p.front = u.cross(v).dot(o) > 0;
    quads.push_back(p);
    int x0, x1, y0, y1;
    if (!ProjectedBox({o, o + u, o + u + v, o + v}, cam, near, &x0, &x1, &y0, &y1)) continue;
    const Eigen::Matrix3d& h = p.H;
    for (int y = y0; y <= y1; ++y) {
      double a = h(0, 0) * x0 + h(0, 1) * y + h(0, 2);
      double b = h(1, 0) * x0 + h(1, 1) * y + h(1, 2);
      double w = h(2, 0) * x0 + h(2, 1) * y + h(2, 2);
      float* zrow = &zbuf[static_cast<size_t>(y) * W];
      int* irow = &ids[static_cast<size_t>(y) * W];
      for (int x = x0; x <= x1; ++x, a += h(0, 0), b += h(1, 0), w += h(2, 0)) {
        if (!(w > 0) || w > max_inv_z) continue;
        if (a < 0 || a > w || b < 0 || b > w) continue;  // s, t ∈ [0, 1]
        const float zb = static_cast<float>(w) * p.bias;
        if (zb > zrow[x]) {
          zrow[x] = zb;
          irow[x] = static_cast<int>(qi);
        }
      }
    }
  }

  return quads;
}

// --- Meshes: rasterised triangles, 1/z interpolated linearly in screen space; the faces' colours.
std::vector<Eigen::Vector3f> RasterizeMeshes(const std::vector<RenderMesh>& meshes, const PinholeCamera& cam,
                                             const RenderOptions& options, int num_quads,
                                             DepthBuffer* buffer) {
  const int W = buffer->W, H = buffer->H;
  std::vector<float>& zbuf = buffer->zbuf;
  std::vector<int>& ids = buffer->ids;
  const double near = options.near_m;
  std::vector<Eigen::Vector3f> face_colors;
  const Eigen::Vector3d light = options.light_direction_in_world.normalized();
  const Eigen::Vector3d camera_center = -cam.R.transpose() * cam.t;
  for (const RenderMesh& mesh : meshes) {
    if (mesh.faces == nullptr) throw Error("RenderMesh without faces");
    const RowMatrixX3i& F = *mesh.faces;
    const RowMatrixX3d& X = mesh.vertices_in_world;
    const int V = static_cast<int>(X.rows());
    if (F.rows() > 0 && (F.minCoeff() < 0 || F.maxCoeff() >= V)) {
      throw Error(StrCat("RenderMesh face vertex ids outside [0, ", V, ")"));
    }
    const int base = num_quads + static_cast<int>(face_colors.size());
    face_colors.resize(face_colors.size() + F.rows());
    std::vector<Eigen::Vector3d> pc(V);
    std::vector<Eigen::Vector2d> px(V);
    for (int i = 0; i < V; ++i) {
      pc[i] = cam.R * X.row(i).transpose() + cam.t;
      const Eigen::Vector3d k = cam.K * pc[i];
      px[i] = k.head<2>() / k.z();
    }
    for (int f = 0; f < F.rows(); ++f) {
      const int i0 = F(f, 0), i1 = F(f, 1), i2 = F(f, 2);
      const Eigen::Vector3d x0w = X.row(i0), x1w = X.row(i1), x2w = X.row(i2);
      Eigen::Vector3d n = (x1w - x0w).cross(x2w - x0w);
      const double nn = n.norm();
      if (nn > 0) n /= nn;
      if (n.dot(camera_center - x0w) < 0) n = -n;  // two-sided lighting
      const Eigen::Vector3d to_camera = (camera_center - x0w).normalized();
      const double diffuse = (1 - options.headlight) * std::max(0.0, n.dot(light)) +
                             options.headlight * std::max(0.0, n.dot(to_camera));
      const double shade = options.ambient + (1 - options.ambient) * diffuse;
      face_colors[base - num_quads + f] = (mesh.color_bgr * shade).cast<float>();
      if (pc[i0].z() < near || pc[i1].z() < near || pc[i2].z() < near) continue;
      const Eigen::Vector2d &p0 = px[i0], &p1 = px[i1], &p2 = px[i2];
      const double area = (p1.x() - p0.x()) * (p2.y() - p0.y()) - (p1.y() - p0.y()) * (p2.x() - p0.x());
      if (std::abs(area) < 1e-12) continue;
      const int bx0 = std::max(0, static_cast<int>(std::ceil(std::min({p0.x(), p1.x(), p2.x()}))));
      const int bx1 = std::min(W - 1, static_cast<int>(std::floor(std::max({p0.x(), p1.x(), p2.x()}))));
      const int by0 = std::max(0, static_cast<int>(std::ceil(std::min({p0.y(), p1.y(), p2.y()}))));
      const int by1 = std::min(H - 1, static_cast<int>(std::floor(std::max({p0.y(), p1.y(), p2.y()}))));
      if (bx0 > bx1 || by0 > by1) continue;
      const double inv_area = 1.0 / area;
      const double iz0 = 1.0 / pc[i0].z(), iz1 = 1.0 / pc[i1].z(), iz2 = 1.0 / pc[i2].z();
      // Edge functions e_k(x, y) = A_k x + B_k y + C_k, barycentric b_k = e_k / area.
      auto edge = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, double* A, double* B, double* C) {
        *A = a.y() - b.y();
        *B = b.x() - a.x();
        *C = a.x() * b.y() - a.y() * b.x();
      };
      double A0, B0, C0, A1, B1, C1;
      edge(p1, p2, &A0, &B0, &C0);  // opposite vertex 0
      edge(p2, p0, &A1, &B1, &C1);
      const int id = base + f;
      for (int y = by0; y <= by1; ++y) {
        float* zrow = &zbuf[static_cast<size_t>(y) * W];
        int* irow = &ids[static_cast<size_t>(y) * W];
        for (int x = bx0; x <= bx1; ++x) {
          const double b0 = (A0 * x + B0 * y + C0) * inv_area;
          const double b1 = (A1 * x + B1 * y + C1) * inv_area;
          const double b2 = 1.0 - b0 - b1;
          if (b0 < 0 || b1 < 0 || b2 < 0) continue;
          const float iz = static_cast<float>(b0 * iz0 + b1 * iz1 + b2 * iz2);
          if (iz > zrow[x]) {
            zrow[x] = iz;
            irow[x] = id;
          }
        }
      }
    }
  }

  return face_colors;
}

// --- Shading (deferred: one texture lookup per pixel): the sky, the quads' textures, the faces.
cv::Mat ShadePixels(const DepthBuffer& buffer, const std::vector<PreparedQuad>& quads,
                    const std::vector<Eigen::Vector3f>& face_colors, int num_quads,
                    const PinholeCamera& cam) {
  const int W = buffer.W, H = buffer.H;
  const std::vector<int>& ids = buffer.ids;
  cv::Mat out(H, W, CV_32FC3);
  const Eigen::Matrix3d Kinv = cam.K.inverse();
  const Eigen::Matrix3d Rt = cam.R.transpose();
  const Eigen::Vector3f horizon(228, 222, 214), zenith(225, 165, 105), below(150, 150, 150);
  for (int y = 0; y < H; ++y) {
    const int* irow = &ids[static_cast<size_t>(y) * W];
    float* orow = out.ptr<float>(y);
    for (int x = 0; x < W; ++x) {
      const int id = irow[x];
      float* bgr = orow + 3 * x;
      if (id < 0) {
        const Eigen::Vector3d d = Rt * (Kinv * Eigen::Vector3d(x, y, 1.0));
        const double e = d.y() / d.norm();
        Eigen::Vector3f c;
        if (e >= 0) {
          const float f = static_cast<float>(std::pow(e, 0.6));
          c = (1 - f) * horizon + f * zenith;
        } else {
          const float f = static_cast<float>(std::min(1.0, -4 * e));
          c = (1 - f) * horizon + f * below;
        }
        bgr[0] = c[0];
        bgr[1] = c[1];
        bgr[2] = c[2];
      } else if (id < num_quads) {
        const PreparedQuad& p = quads[id];
        if (!p.front && !p.quad->two_sided) {
          for (int c = 0; c < 3; ++c) bgr[c] = static_cast<float>(p.quad->back_color_bgr[c]);
          continue;
        }
        const Eigen::Matrix3d& h = p.H;
        const double a = h(0, 0) * x + h(0, 1) * y + h(0, 2);
        const double b = h(1, 0) * x + h(1, 1) * y + h(1, 2);
        const double w = h(2, 0) * x + h(2, 1) * y + h(2, 2);
        const double s = a / w, t = b / w;
        const double dsdx = (h(0, 0) - s * h(2, 0)) / w, dsdy = (h(0, 1) - s * h(2, 1)) / w;
        const double dtdx = (h(1, 0) - t * h(2, 0)) / w, dtdy = (h(1, 1) - t * h(2, 1)) / w;
        SampleFiltered(*p.mips, s, t, dsdx, dtdx, dsdy, dtdy, bgr);
      } else {
        const Eigen::Vector3f& c = face_colors[id - num_quads];
        bgr[0] = c[0];
        bgr[1] = c[1];
        bgr[2] = c[2];
      }
    }
  }
  return out;
}

cv::Mat RenderPinhole(const Scene& scene, const std::vector<std::vector<cv::Mat>>& local_mips,
                      const std::vector<RenderMesh>& meshes, const PinholeCamera& cam,
                      const RenderOptions& options) {
  DepthBuffer buffer(cam.width, cam.height);
  const std::vector<PreparedQuad> quads = RasterizeQuads(scene, local_mips, cam, options, &buffer);
  const int num_quads = static_cast<int>(scene.quads.size());
  const std::vector<Eigen::Vector3f> face_colors =
      RasterizeMeshes(meshes, cam, options, num_quads, &buffer);
  return ShadePixels(buffer, quads, face_colors, num_quads, cam);
}

// ---------------------------------------------------------------------------------------------
// Distortion: the supersampled image is resampled from a pinhole image at the exact undistorted
// position of each pixel. Cached per thread for the last camera.

struct DistortionMap {
  Eigen::Matrix3d K;
  std::array<double, 14> coefficients{};
  int width = 0, height = 0, supersample = 0;
  Eigen::Matrix3d K_virtual;
  int virtual_width = 0, virtual_height = 0;
  cv::Mat map_x, map_y;  // CV_32FC1, supersampled size; −1 where the model has no inverse
};

// K at the supersampled resolution: pixel centres stay at integers (OpenCV's convention), so a
// low-resolution pixel (x, y) is the block centred at ((x + ½)·S − ½, (y + ½)·S − ½).
Eigen::Matrix3d SupersampledK(const Eigen::Matrix3d& K, int S) {
  Eigen::Matrix3d Ks = K;
  Ks(0, 0) *= S;
  Ks(0, 1) *= S;
  Ks(1, 1) *= S;
  Ks(0, 2) = (K(0, 2) + 0.5) * S - 0.5;
  Ks(1, 2) = (K(1, 2) + 0.5) * S - 0.5;
  return Ks;
}

const DistortionMap& GetDistortionMap(const CameraIntrinsics& intr, const Coefficients& coeffs, int S) {
  thread_local DistortionMap cache;
  if (cache.width == intr.image_width && cache.height == intr.image_height && cache.supersample == S &&
      cache.K == intr.camera_matrix && cache.coefficients == coeffs.c) {
    return cache;
  }
  DistortionMap m;
  m.K = intr.camera_matrix;
  m.coefficients = coeffs.c;
  m.width = intr.image_width;
  m.height = intr.image_height;
  m.supersample = S;
  const int Ws = m.width * S, Hs = m.height * S;
  const Eigen::Matrix3d Ks = SupersampledK(m.K, S);
  const double fx = Ks(0, 0), skew = Ks(0, 1), fy = Ks(1, 1), cx = Ks(0, 2), cy = Ks(1, 2);
  cv::Mat nx(Hs, Ws, CV_64FC1), ny(Hs, Ws, CV_64FC1), ok(Hs, Ws, CV_8UC1);
  // The pinhole image may extend at most this far beyond the output (undistorted offsets).
  const double limit_u = 2.0 * Ws, limit_v = 2.0 * Hs;
  double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
  for (int y = 0; y < Hs; ++y) {
    for (int x = 0; x < Ws; ++x) {
      const double yd = (y - cy) / fy;
      const double xd = (x - cx - skew * yd) / fx;
      Eigen::Vector2d xu;
      bool valid = Undistort(coeffs, Eigen::Vector2d(xd, yd), &xu);
      double u = 0, v = 0;
      if (valid) {
        u = fx * xu.x() + skew * xu.y();  // relative to the principal point
        v = fy * xu.y();
        valid = std::abs(u) <= limit_u && std::abs(v) <= limit_v;
      }
      ok.at<uint8_t>(y, x) = valid;
      nx.at<double>(y, x) = u;
      ny.at<double>(y, x) = v;
      if (valid) {
        umin = std::min(umin, u);
        umax = std::max(umax, u);
        vmin = std::min(vmin, v);
        vmax = std::max(vmax, v);
      }
    }
  }
  if (umin > umax) throw Error("distortion model has no valid inverse anywhere in the image");
  const int margin = 3;
  m.K_virtual = Ks;
  m.K_virtual(0, 2) = margin - std::floor(umin);
  m.K_virtual(1, 2) = margin - std::floor(vmin);
  m.virtual_width = static_cast<int>(std::ceil(umax) - std::floor(umin)) + 2 * margin + 1;
  m.virtual_height = static_cast<int>(std::ceil(vmax) - std::floor(vmin)) + 2 * margin + 1;
  m.map_x.create(Hs, Ws, CV_32FC1);
  m.map_y.create(Hs, Ws, CV_32FC1);
  for (int y = 0; y < Hs; ++y) {
    for (int x = 0; x < Ws; ++x) {
      const bool valid = ok.at<uint8_t>(y, x);
      m.map_x.at<float>(y, x) = valid ? static_cast<float>(nx.at<double>(y, x) + m.K_virtual(0, 2)) : -10.f;
      m.map_y.at<float>(y, x) = valid ? static_cast<float>(ny.at<double>(y, x) + m.K_virtual(1, 2)) : -10.f;
    }
  }
  cache = std::move(m);
  return cache;
}

}  // namespace

// -----------------------------------------------------------------------------------------------

void BuildMipmaps(TexturedQuad* quad) {
  CheckTexture(quad->texture, "BuildMipmaps");
  quad->mipmaps = MakeMipmaps(quad->texture);
}

bool SceneOptions::Check() const {
  return std::isfinite(ground_half_size_m) && ground_half_size_m > 0 && std::isfinite(floor_y) &&
         std::isfinite(wall_distance_m) && wall_distance_m > 0 && std::isfinite(wall_height_m) &&
         wall_height_m > 0 && ground_tiles >= 1 && ground_tiles <= 16 && wall_tiles >= 1 &&
         wall_tiles <= 16 && texture_pixels >= 16 && texture_pixels <= 8192 &&
         tag_pixels_per_bit >= 1 && tag_pixels_per_bit <= 256 && std::isfinite(plate_margin_modules) &&
         plate_margin_modules >= 0;
}

bool RenderOptions::Check() const {
  return supersample >= 1 && supersample <= 8 && ambient >= 0 && ambient <= 1 && headlight >= 0 &&
         headlight <= 1 &&
         std::isfinite(near_m) && near_m > 0 && light_direction_in_world.allFinite() &&
         light_direction_in_world.norm() > 0;
}

cv::Mat MakeRandomTexture(int cols, int rows, uint32_t seed) {
  VIPCAP_CHECK(cols >= 8 && rows >= 8, "texture too small: ", cols, "x", rows);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const int long_side = std::max(cols, rows);

  // 1. Multi-octave colour noise (value noise, bicubic), contrast-stretched per channel. It is
  // smooth (finest octave ≈ 10 px per cell), so it is summed at a quarter of the resolution and
  // enlarged once.
  const int small_cols = std::max(8, cols / 4), small_rows = std::max(8, rows / 4);
  cv::Mat acc(small_rows, small_cols, CV_32FC3, cv::Scalar::all(0)), up;
  double weight = 1.0;
  for (int octave = 0; octave < 6; ++octave, weight *= 0.6) {
    const int cells = 3 << octave;  // along the long side
    const int gw = std::max(2, cells * cols / long_side + 1), gh = std::max(2, cells * rows / long_side + 1);
    cv::Mat grid(gh, gw, CV_32FC3);
    for (int y = 0; y < gh; ++y) {
      for (int x = 0; x < gw; ++x) {
        for (int c = 0; c < 3; ++c) grid.at<cv::Vec3f>(y, x)[c] = static_cast<float>(255 * uni(rng));
      }
    }
    cv::resize(grid, up, acc.size(), 0, 0, cv::INTER_CUBIC);
    cv::scaleAdd(up, weight, acc, acc);
  }
  std::vector<cv::Mat> channels;
  cv::split(acc, channels);
  for (cv::Mat& ch : channels) cv::normalize(ch, ch, 25, 230, cv::NORM_MINMAX);
  cv::merge(channels, acc);
  cv::Mat small, texture;
  acc.convertTo(small, CV_8UC3);
  cv::resize(small, texture, cv::Size(cols, rows), 0, 0, cv::INTER_CUBIC);

  // 2. Shapes, in random order (dead leaves: what is visible at a point is a shape of any size).
  struct Shape {
    double size;
    int type;
    double x, y, angle, aspect;
    cv::Scalar color;
    uint32_t sub_seed;
  };
  // "Dead leaves": sizes with density ∝ size⁻³ on [min_size, max_size], so every octave of
  // scale covers about the same area (the statistics of natural images; features at all
  // scales). E[size²] = 2 ln(max/min) / (min⁻² − max⁻²); shapes cover ~0.4 size² on average;
  // enough shapes to cover each texel kCoverage times.
  constexpr double kCoverage = 2.0;
  const double min_size = 4.0, max_size = std::max(6.0, long_side / 4.0);
  const double inv_min2 = 1 / (min_size * min_size), inv_max2 = 1 / (max_size * max_size);
  const double mean_size2 = 2 * std::log(max_size / min_size) / (inv_min2 - inv_max2);
  const int num_shapes = std::max(20, static_cast<int>(kCoverage * cols * rows / (0.4 * mean_size2)));
  std::vector<Shape> shapes(num_shapes);
  for (Shape& s : shapes) {
    s.size = 1 / std::sqrt(inv_min2 - uni(rng) * (inv_min2 - inv_max2));  // inverse CDF
    s.type = static_cast<int>(uni(rng) * 5) % 5;
    s.x = uni(rng) * cols;
    s.y = uni(rng) * rows;
    s.angle = uni(rng) * 2 * kPi;
    s.aspect = 0.25 + 0.75 * uni(rng);
    s.color = cv::Scalar(255 * uni(rng), 255 * uni(rng), 255 * uni(rng));
    s.sub_seed = static_cast<uint32_t>(rng());
  }
  constexpr int kShift = 4;  // sub-pixel vertex precision for OpenCV's drawing functions
  constexpr double kScale = 1 << kShift;
  auto fixed = [&](double x, double y) { return cv::Point(cvRound(x * kScale), cvRound(y * kScale)); };
  for (const Shape& s : shapes) {
    const double r = s.size / 2;
    // Anti-aliased edges where they are visible; the smallest shapes are mip-filtered anyway.
    const int line_type = s.size > 8 ? cv::LINE_AA : cv::LINE_8;
    const double ca = std::cos(s.angle), sa = std::sin(s.angle);
    switch (s.type) {
      case 0:  // disc
        cv::circle(texture, fixed(s.x, s.y), cvRound(r * kScale), s.color, cv::FILLED, line_type, kShift);
        break;
      case 1:  // ring
        cv::circle(texture, fixed(s.x, s.y), cvRound(r * kScale), s.color,
                   std::max(1, static_cast<int>(r * s.aspect * 0.5)), line_type, kShift);
        break;
      case 2: {  // rotated rectangle
        const double hw = r, hh = r * s.aspect;
        std::vector<cv::Point> pts;
        for (int k = 0; k < 4; ++k) {
          const double lx = (k == 0 || k == 3) ? -hw : hw, ly = (k < 2) ? -hh : hh;
          pts.push_back(fixed(s.x + ca * lx - sa * ly, s.y + sa * lx + ca * ly));
        }
        cv::fillConvexPoly(texture, pts, s.color, line_type, kShift);
        break;
      }
      case 3: {  // star-shaped polygon, 3–7 vertices
        std::mt19937 sub(s.sub_seed);
        std::uniform_real_distribution<double> u2(0.0, 1.0);
        const int n = 3 + static_cast<int>(u2(sub) * 5) % 5;
        std::vector<double> angles(n);
        for (double& a : angles) a = u2(sub) * 2 * kPi;
        std::sort(angles.begin(), angles.end());
        std::vector<cv::Point> pts;
        for (double a : angles) {
          const double rr = r * (0.35 + 0.65 * u2(sub));
          pts.push_back(fixed(s.x + rr * std::cos(a), s.y + rr * std::sin(a)));
        }
        std::vector<std::vector<cv::Point>> polys{pts};
        cv::fillPoly(texture, polys, s.color, line_type, kShift);
        break;
      }
      default:  // line segment
        cv::line(texture, fixed(s.x - ca * r, s.y - sa * r), fixed(s.x + ca * r, s.y + sa * r), s.color,
                 std::max(1, static_cast<int>(r * s.aspect * 0.2)), line_type, kShift);
        break;
    }
  }
  return texture;
}

TexturedQuad TagQuad(const std::string& family, int id, const std::array<Eigen::Vector3d, 4>& c,
                     int pixels_per_bit) {
  const AprilTagLayout layout = GetAprilTagLayout(family);
  // Tag frame: x right (corner 3 → 2, 0 → 1), y down (corner 3 → 0, 2 → 1).
  const Eigen::Vector3d ex = 0.5 * ((c[2] - c[3]) + (c[1] - c[0]));
  const Eigen::Vector3d ey = 0.5 * ((c[0] - c[3]) + (c[1] - c[2]));
  const Eigen::Vector3d center = 0.25 * (c[0] + c[1] + c[2] + c[3]);
  const double k = static_cast<double>(layout.total_width) / layout.width_at_border;
  TexturedQuad q;
  q.origin = center - 0.5 * k * (ex + ey);
  q.u_axis = k * ex;
  q.v_axis = k * ey;
  q.texture = AprilTagImage(family, id, pixels_per_bit);
  q.layer = 2;
  q.two_sided = false;
  BuildMipmaps(&q);
  return q;
}

namespace {

void AddGroundAndWalls(const SceneOptions& o, Scene* scene) {
  const int num_ground = o.ground_tiles * o.ground_tiles, num_wall = 4 * o.wall_tiles;
  std::seed_seq seq{o.seed, 0x5eedu};
  std::vector<uint32_t> seeds(num_ground + num_wall);
  seq.generate(seeds.begin(), seeds.end());
  int next_seed = 0;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  // Ground: tiles in rows along +z, columns along +x; each tile's front faces up (x × z = −y).
  const double g = o.ground_half_size_m, tile = 2 * g / o.ground_tiles;
  for (int r = 0; r < o.ground_tiles; ++r) {
    for (int c = 0; c < o.ground_tiles; ++c) {
      TexturedQuad q;
      q.origin = Eigen::Vector3d(-g + c * tile, o.floor_y, -g + r * tile);
      q.u_axis = Eigen::Vector3d(tile, 0, 0);
      q.v_axis = Eigen::Vector3d(0, 0, tile);
      q.texture = MakeRandomTexture(o.texture_pixels, o.texture_pixels, seeds[next_seed++]);
      BuildMipmaps(&q);
      scene->quads.push_back(std::move(q));
    }
  }
  // Walls: each wall_tiles quads side by side, front facing the origin.
  const double d = o.wall_distance_m, hgt = o.wall_height_m, width = 2 * d / o.wall_tiles;
  // texture_pixels on the long side, the other side by the tile's aspect (square texels).
  int cols = o.texture_pixels, rows = o.texture_pixels;
  if (width >= hgt) {
    rows = std::max(16, static_cast<int>(std::lround(o.texture_pixels * hgt / width)));
  } else {
    cols = std::max(16, static_cast<int>(std::lround(o.texture_pixels * width / hgt)));
  }
  const Eigen::Vector3d dirs[4] = {Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ(),
                                   -Eigen::Vector3d::UnitX()};
  for (const Eigen::Vector3d& f : dirs) {
    const Eigen::Vector3d right = (-up).cross(f);  // for a viewer at the origin facing f
    for (int k = 0; k < o.wall_tiles; ++k) {
      TexturedQuad w;
      w.origin = d * f + (-d + k * width) * right + (o.floor_y + hgt) * up;
      w.u_axis = width * right;
      w.v_axis = -hgt * up;
      w.texture = MakeRandomTexture(cols, rows, seeds[next_seed++]);
      BuildMipmaps(&w);
      scene->quads.push_back(std::move(w));
    }
  }
}

}  // namespace

Scene MakeSyntheticScene(const SceneOptions& options) {
  if (!options.Check()) throw Error("MakeSyntheticScene: invalid SceneOptions");
  Scene scene;
  AddGroundAndWalls(options, &scene);
  return scene;
}

Scene MakeSyntheticScene(const SceneOptions& options, const Board& board) {
  if (!options.Check()) throw Error("MakeSyntheticScene: invalid SceneOptions");
  std::string problem;
  if (!board.Check(&problem)) throw Error("MakeSyntheticScene: invalid board: " + problem);
  Scene scene;
  AddGroundAndWalls(options, &scene);
  const AprilTagLayout layout = GetAprilTagLayout(board.family);

  struct TagFrame {
    Eigen::Vector3d center, x, y, n;
    double module;
  };
  std::vector<TagFrame> frames;
  for (const BoardTag& tag : board.tags) {
    const auto& c = tag.corners_in_board;
    TagFrame f;
    f.center = 0.25 * (c[0] + c[1] + c[2] + c[3]);
    const Eigen::Vector3d ex = 0.5 * ((c[2] - c[3]) + (c[1] - c[0]));
    const Eigen::Vector3d ey = 0.5 * ((c[0] - c[3]) + (c[1] - c[2]));
    f.x = ex.normalized();
    f.y = (ey - ey.dot(f.x) * f.x).normalized();
    f.n = f.x.cross(f.y);
    f.module = 0.5 * (ex.norm() + ey.norm()) / layout.width_at_border;
    frames.push_back(f);
    scene.quads.push_back(TagQuad(board.family, tag.id, c, options.tag_pixels_per_bit));
  }
  if (!options.board_plate) return scene;

  // One plate per plane of tags (normals within 1°, offsets within 1 mm).
  std::vector<int> plane_of(frames.size(), -1);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (plane_of[i] >= 0) continue;
    plane_of[i] = static_cast<int>(i);
    for (size_t j = i + 1; j < frames.size(); ++j) {
      if (plane_of[j] < 0 && frames[i].n.dot(frames[j].n) > std::cos(kPi / 180) &&
          std::abs(frames[i].n.dot(frames[j].center - frames[i].center)) < 1e-3) {
        plane_of[j] = static_cast<int>(i);
      }
    }
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    if (plane_of[i] != static_cast<int>(i)) continue;
    const TagFrame& ref = frames[i];
    double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
    for (size_t j = 0; j < frames.size(); ++j) {
      if (plane_of[j] != static_cast<int>(i)) continue;
      const TagFrame& f = frames[j];
      const double half = 0.5 * layout.total_width * f.module + options.plate_margin_modules * f.module;
      for (int sx = -1; sx <= 1; sx += 2) {
        for (int sy = -1; sy <= 1; sy += 2) {
          const Eigen::Vector3d p = f.center + sx * half * f.x + sy * half * f.y - ref.center;
          xmin = std::min(xmin, p.dot(ref.x));
          xmax = std::max(xmax, p.dot(ref.x));
          ymin = std::min(ymin, p.dot(ref.y));
          ymax = std::max(ymax, p.dot(ref.y));
        }
      }
    }
    TexturedQuad plate;
    plate.origin = ref.center + xmin * ref.x + ymin * ref.y;
    plate.u_axis = (xmax - xmin) * ref.x;
    plate.v_axis = (ymax - ymin) * ref.y;
    plate.texture = cv::Mat(1, 1, CV_8UC1, cv::Scalar(255));
    plate.layer = 1;
    plate.two_sided = false;
    BuildMipmaps(&plate);
    scene.quads.push_back(std::move(plate));
  }
  return scene;
}

Eigen::Vector2d DistortNormalized(const Eigen::VectorXd& distortion, const Eigen::Vector2d& xy) {
  const Coefficients c = PadDistortion(distortion);
  return Distort(c, xy.x(), xy.y());
}

bool ProjectPoint(const CameraIntrinsics& intrinsics, const Eigen::Matrix4d& cam_from_world,
                  const Eigen::Vector3d& x_in_world, Eigen::Vector2d* pixel) {
  const Eigen::Vector3d p = cam_from_world.topLeftCorner<3, 3>() * x_in_world + cam_from_world.topRightCorner<3, 1>();
  if (!(p.z() > 1e-9)) return false;
  const Eigen::Vector2d xd = DistortNormalized(intrinsics.distortion, p.head<2>() / p.z());
  const Eigen::Vector3d q = intrinsics.camera_matrix * Eigen::Vector3d(xd.x(), xd.y(), 1.0);
  *pixel = q.head<2>();
  return true;
}

cv::Mat RenderFrame(const Scene& scene, const std::vector<RenderMesh>& meshes,
                    const CameraIntrinsics& intrinsics, const Eigen::Matrix4d& cam_from_world,
                    const RenderOptions& options) {
  std::string problem;
  if (!intrinsics.Check(&problem)) throw Error("RenderFrame: invalid intrinsics: " + problem);
  if (!options.Check()) throw Error("RenderFrame: invalid RenderOptions");
  VIPCAP_CHECK(cam_from_world.allFinite(), "cam_from_world not finite");
  const Coefficients coeffs = PadDistortion(intrinsics.distortion);

  // Textures: use each quad's mipmaps, or build a temporary chain.
  std::vector<std::vector<cv::Mat>> local_mips(scene.quads.size());
  for (size_t i = 0; i < scene.quads.size(); ++i) {
    const TexturedQuad& q = scene.quads[i];
    CheckTexture(q.texture, StrCat("RenderFrame: quad ", i).c_str());
    VIPCAP_CHECK(q.layer >= 0, "quad ", i, " has a negative layer");
    const bool usable = !q.mipmaps.empty() && q.mipmaps[0].size() == q.texture.size() &&
                        q.mipmaps[0].type() == q.texture.type() && q.mipmaps.back().total() == 1;
    if (!usable) local_mips[i] = MakeMipmaps(q.texture);
  }

  const int S = options.supersample;
  PinholeCamera cam;
  cam.R = cam_from_world.topLeftCorner<3, 3>();
  cam.t = cam_from_world.topRightCorner<3, 1>();
  cv::Mat hires;
  if (coeffs.zero) {
    cam.K = SupersampledK(intrinsics.camera_matrix, S);
    cam.width = intrinsics.image_width * S;
    cam.height = intrinsics.image_height * S;
    hires = RenderPinhole(scene, local_mips, meshes, cam, options);
  } else {
    const DistortionMap& map = GetDistortionMap(intrinsics, coeffs, S);
    cam.K = map.K_virtual;
    cam.width = map.virtual_width;
    cam.height = map.virtual_height;
    const cv::Mat pinhole = RenderPinhole(scene, local_mips, meshes, cam, options);
    cv::remap(pinhole, hires, map.map_x, map.map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  }
  cv::Mat low;
  if (S == 1) {
    low = hires;
  } else {
    cv::resize(hires, low, cv::Size(intrinsics.image_width, intrinsics.image_height), 0, 0, cv::INTER_AREA);
  }
  cv::Mat out;
  low.convertTo(out, CV_8UC3);
  return out;
}

Eigen::Matrix4d CamFromWorldLookingAt(const Eigen::Vector3d& center,
                                      const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - center).normalized();                      // forward
  const Eigen::Vector3d x = (-Eigen::Vector3d::UnitY()).cross(z).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                                          // down
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  cam_from_world.topLeftCorner<3, 3>() = world_from_cam.transpose();
  cam_from_world.topRightCorner<3, 1>() = -world_from_cam.transpose() * center;
  return cam_from_world;
}

}  // namespace vipcap
