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

// Where every interval's lambda ds is at most this, auto's RK4 collocation takes its difference
// Jacobian with RK4 steps of two intervals (CollocationOptions::jacobian_stride = 2): lambda 2 ds
// <= 1 keeps its relative error near 1 %. On the soft arm of bench_rod.py (N 100, dt 5 ms,
// lambda ds about 0.3) a step took 19 % (undamped) and 23 % (damped) fewer instructions for
// 0.4 more Newton iterations; on the convergence grid with stride 2 everywhere the same runs
// converged, mean iterations 6.68 -> 6.70.
constexpr double kCoarseJacobianPerInterval = 0.5;

// 1 (single shooting) up to kSingleShootingExponent, else ceil(exponent / kSegmentExponent)
// segments rounded up to a multiple of ArcLength::kMaxLanes, at least 2 and at most N.
int choose_segments(double exponent, int N);

}  // namespace softarm
