// Heading drift of the IMUs (VIP, von Marcard et al. ECCV 2018): each sensor's orientation
// drifts slowly about the vertical axis y_G of F^G (magnetometer-free heading), so VIP estimates
// per sensor s a slowly varying heading correction δ_s(t) (rad) jointly with the poses.
//
// Correction (applied to the calibrated measurements of inertial/sip.h):
//   corrected global_from_sensor = Ry(δ) · global_from_sensor
//   corrected free acceleration   a' = Ry(δ) (a − g) + g = Ry(δ) a      (g = −9.81 e_y, Ry g = g)
// Ry(δ) = Exp(δ e_y): a right-handed turn by δ about +y. The synthetic generator
// (datasets/synth/synth.h) simulates inertial_from_sensor = G_sᵀ Ry(δ)ᵀ global_from_sensor_true, so
// the correction with the true δ restores the true measurements exactly.
//
// Parameterisation: δ_s is piecewise linear in the state frame t with knots every
// `knot_spacing_frames` frames; knot k sits at frame k·spacing (the last one at or after the
// last frame). Each knot is a Ceres parameter block of size 1 (&knots[s][k]).
//   δ_s(t) = (1 − w) knots[s][k] + w knots[s][k+1],  k = ⌊t / spacing⌋, w = (t mod spacing)/spacing
// At a knot (w = 0) only knots[s][k] is involved.
//
// Terms on the knots (autodiff, unitless residuals):
//   HeadingSmoothnessTerm  r = (δ_{k−1} − 2 δ_k + δ_{k+1}) / σ_smooth     (σ in rad)
//   HeadingPriorTerm       r = δ_k / σ_prior                              (σ in rad): the weak
//                          absolute prior that fixes the gauge where nothing observes a knot.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <ceres/ceres.h>

#include "core/rotation.h"

namespace vipcap {

// Ry(δ) = Exp(δ e_y), templated for Jets.
template <typename T>
Mat3<T> RotationAboutY(const T& angle) {
  using std::cos;
  using std::sin;
  const T c = cos(angle), s = sin(angle);
  Mat3<T> r;
  r << c, T(0), s,      //
      T(0), T(1), T(0),  //
      -s, T(0), c;
  return r;
}

struct HeadingDrift {
  int num_frames = 0;            // state frames covered
  int knot_spacing_frames = 60;  // frames between knots (≥ 1)
  std::vector<std::vector<double>> knots;  // [sensor][k] (rad), num_knots() per sensor; one
                                           // row: the same drift for every sensor; an empty
                                           // row: that sensor's drift is not estimated (δ = 0,
                                           // no knots, no terms, no heading blocks)

  // All knots 0 (no correction): num_sensors × NumKnots(num_frames, spacing).
  static HeadingDrift Zero(int num_sensors, int num_frames, int knot_spacing_frames);
  // K = ceil((N − 1) / spacing) + 1 for N ≥ 1 (0 for N = 0).
  static int NumKnots(int num_frames, int knot_spacing_frames);
  int num_knots() const { return NumKnots(num_frames, knot_spacing_frames); }
  int num_sensors() const { return static_cast<int>(knots.size()); }
  // The row of `knots` sensor s uses: s, or 0 for every sensor when knots has one row (one
  // drift per person). Error for a sensor out of range.
  int Row(int sensor) const;
  // Whether sensor s has knots (its row is not empty).
  bool Estimated(int sensor) const { return !knots[Row(sensor)].empty(); }
  // δ_s(t) (rad); 0 for a sensor that is not estimated. frame in [0, num_frames).
  double At(int sensor, int frame) const;
  // Sizes consistent (every sensor has num_knots() knots or none, spacing ≥ 1, knots finite).
  bool Check(std::string* problem = nullptr) const;
};

// The knot blocks δ(t) of one sensor and frame depends on: δ = (1 − weight1)·*knot0 +
// weight1·*knot1. knot1 is null (and weight1 = 0) at a knot.
struct HeadingRef {
  double* knot0 = nullptr;
  double* knot1 = nullptr;
  double weight1 = 0.0;
};
// Sensor must be Estimated().
HeadingRef MakeHeadingRef(HeadingDrift* drift, int sensor, int frame);

// r = (δ_{k−1} − 2 δ_k + δ_{k+1}) / σ. Parameters: three consecutive knots (1 each).
struct HeadingSmoothnessTerm {
  explicit HeadingSmoothnessTerm(double sigma_rad) : inv_sigma(1.0 / sigma_rad) {}
  double inv_sigma;
  template <typename T>
  bool operator()(const T* a, const T* b, const T* c, T* residual) const {
    residual[0] = inv_sigma * (a[0] - 2.0 * b[0] + c[0]);
    return true;
  }
  static ceres::CostFunction* Create(double sigma_rad) {
    return new ceres::AutoDiffCostFunction<HeadingSmoothnessTerm, 1, 1, 1, 1>(
        new HeadingSmoothnessTerm(sigma_rad));
  }
};

// r = δ_k / σ0. Parameter: one knot.
struct HeadingPriorTerm {
  explicit HeadingPriorTerm(double sigma_rad) : inv_sigma(1.0 / sigma_rad) {}
  double inv_sigma;
  template <typename T>
  bool operator()(const T* knot, T* residual) const {
    residual[0] = inv_sigma * knot[0];
    return true;
  }
  static ceres::CostFunction* Create(double sigma_rad) {
    return new ceres::AutoDiffCostFunction<HeadingPriorTerm, 1, 1>(new HeadingPriorTerm(sigma_rad));
  }
};

}  // namespace vipcap
