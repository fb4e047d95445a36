// How hard one time step's boundary-value problem is for shooting, and which method solves it.
//
// Linearized about a straight rod, the arc-length ODE (3.1), (3.2) of a time step with the
// BDF formula (3.3) has exponential solutions exp(+-lambda s): shear waves with
// lambda = c0 sqrt(rho A / (K_se + c0 B_se)) and bending with
// lambda = sqrt(c0) (rho A / (K_bt + c0 B_bt))^(1/4) (K, B of (3.8), (3.9); c0 ~ 1.5 / dt).
// Shooting amplifies errors of its unknowns by about exp(int lambda ds): the exponent below.
#pragma once
#include "softarm/workspace.hpp"

namespace softarm {

struct SensitivityEstimate {
  double shear = 0;      // int_0^L lambda_shear ds
  double bending = 0;    // int_0^L lambda_bending ds
  double exponent = 0;   // max of the two: shooting amplifies errors by exp(exponent)
  double per_interval = 0;  // the largest lambda ds of one interval
};

// From the per-point caches of the step being solved (ws.c0, ws.cache: call after the
// stepper's fill_caches). Zero for a static solve (c0 = 0).
SensitivityEstimate estimate_sensitivity(const RodModel& model, const Workspace& ws);

// Exponents up to kSingleShootingExponent: single shooting converges from the warm start
// (the steel cantilever at dt = 2 ms has 8.7 with BDF2 and 10.0 with the trapezoidal rule, and
// needs about one Newton iteration per step).
constexpr double kSingleShootingExponent = 12.0;
// Above it, segments of at most this exponent each (collocation.hpp), their count rounded up to
// whole groups of the residual sweeps' SIMD lanes (4 with AVX2), down to one interval per
// segment. 4 was slower than 2.5 (the Newton steps contract better on shorter segments: 514
// against 387 us per step on the soft arm of bench_rod.py, N 100, dt 5 ms, undamped); with the
// sweeps in lanes, 3 and whole groups took 20 % fewer instructions there than 2.5 unrounded (12
// segments instead of 14; damped: 8 either way), the convergence grid unchanged.
constexpr double kSegmentExponent = 3.0;

// Where one interval's lambda ds exceeds this, RK4 in arc length (stable for lambda ds up to
// about 2.8 on the real axis) gives way to the trapezoidal rule over all nodes
// (collocation.hpp, ArcLengthScheme::Trapezoidal).
constexpr double kTrapezoidalPerInterval = 1.0;

// auto's RK4 collocation takes its difference Jacobian with RK4 steps of `stride` intervals
// (CollocationOptions::jacobian_stride): the largest stride up to kMaxJacobianStride whose step
// keeps lambda stride ds <= kCoarseJacobianStep, where the Jacobian's relative error, about
// (lambda stride ds)^5 / 120, stays near 1 %. On the soft arm of bench_rod.py (N 100, dt 5 ms,
// lambda ds 0.17 damped, 0.22 undamped) stride 2 took 19 % (undamped) and 23 % (damped) fewer
// instructions than single steps for 0.4 more Newton iterations; stride 3 saves a further 4 %
// and 2 % of the time for 0.3-0.6 more. On the convergence grid the same runs converged with
// stride 2 everywhere (mean iterations 6.68 -> 6.70).
constexpr double kCoarseJacobianStep = 1.0;
constexpr int kMaxJacobianStride = 3;
// The stride for a rod whose largest lambda ds is `per_interval` (1 where it is not finite).
int choose_jacobian_stride(double per_interval);

// 1 (single shooting) up to kSingleShootingExponent, else ceil(exponent / kSegmentExponent)
// segments rounded up to a multiple of ArcLength::kMaxLanes, at least 2 and at most N.
int choose_segments(double exponent, int N);

}  // namespace softarm
