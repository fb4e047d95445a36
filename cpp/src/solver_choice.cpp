#include "softarm/solver_choice.hpp"

#include "softarm/arclength.hpp"

#include <algorithm>
#include <cmath>

namespace softarm {

SensitivityEstimate estimate_sensitivity(const RodModel& model, const Workspace& ws) {
  SensitivityEstimate e;
  const double c0 = ws.c0;
  if (!(c0 > 0)) return e;
  const int N = model.N();
  const double ds = model.ds();
  double prev_s = 0, prev_b = 0;
  for (int j = 0; j <= N; ++j) {
    const PointCache& c = ws.cache[2 * j];
    // minv = (K + c0 B)^-1 per component; the softest shear and bending directions.
    const double ms = std::max(c.minv_se.x(), c.minv_se.y());
    const double mb = std::max(c.minv_bt.x(), c.minv_bt.y());
    const double ls = c0 * std::sqrt(c.rho_a * ms);
    const double lb = std::sqrt(c0) * std::pow(c.rho_a * mb, 0.25);
    if (j > 0) {  // trapezoidal rule over the nodes
      e.shear += 0.5 * ds * (ls + prev_s);
      e.bending += 0.5 * ds * (lb + prev_b);
    }
    e.per_interval = std::max(e.per_interval, ds * std::max(ls, lb));
    prev_s = ls;
    prev_b = lb;
  }
  e.exponent = std::max(e.shear, e.bending);
  return e;
}

int choose_jacobian_stride(double per_interval) {
  if (!(per_interval > 0) || !std::isfinite(per_interval)) return 1;
  const double s = std::floor(kCoarseJacobianStep / per_interval);
  return static_cast<int>(std::clamp(s, 1.0, static_cast<double>(kMaxJacobianStride)));
}

int choose_segments(double exponent, int N) {
  if (!(exponent > kSingleShootingExponent)) return 1;
  // Whole groups of the residual sweeps' SIMD lanes (ArcLength::kMaxLanes segments each).
  const int m = static_cast<int>(std::ceil(exponent / kSegmentExponent));
  constexpr int K = ArcLength::kMaxLanes;
  return std::clamp((m + K - 1) / K * K, 2, N);
}

}  // namespace softarm
