// solver="auto": the boundary-value method of each time step chosen from the shooting
// sensitivity estimate (solver_choice.hpp), so that soft arms at small dt converge without the
// user choosing anything. SolveReport says what was picked (method, segments, sensitivity).
//
//   exponent <= kSingleShootingExponent: single shooting (about one Newton iteration with the
//     warm start);
//   above: M = ceil(exponent / kSegmentExponent) shooting segments, rounded up to whole groups
//     of SIMD lanes (collocation.hpp), down to one RK4 interval per segment (M = N).
// A failed solve is retried with more segments (4 M, then N); after a failure the larger count
// is kept for the next kKeep solves at that c0. All of these integrate the same RK4 stage-slot
// scheme, so switching between them does not change the discrete model.
// Where lambda ds > kTrapezoidalPerInterval (or when every RK4 attempt failed), collocation
// with the trapezoidal rule in arc length; it keeps only the nodes' stage slots up to date, so
// the run stays with it until the rod is at rest again. Static solves: single shooting, then
// multiple shooting (multiple_shooting.hpp), then RK4 collocation over all nodes.
#pragma once
#include "softarm/collocation.hpp"
#include "softarm/multiple_shooting.hpp"
#include "softarm/solver_choice.hpp"

namespace softarm {

class AutoSolver : public BoundarySolver {
 public:
  AutoSolver(const ShootingOptions& single, const MultipleShootingOptions& multiple,
             const CollocationOptions& collocation = {})
      : single_(single), multiple_(multiple), collocation_(collocation) {}
  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh) override;

 private:
  ShootingSolver single_;
  MultipleShootingSolver multiple_;
  CollocationSolver collocation_;
  static constexpr int kKeep = 200;
  double keep_c0_ = -1.0;
  int keep_left_ = 0, keep_segments_ = 1;  // segments at least this many for keep_left_ solves
  bool trapezoidal_run_ = false;  // the trapezoidal scheme solved a step since the last rest
  bool collocation_last_ = false;  // the last dynamic solve used collocation
  // The estimate depends on c0 and the sections only: kept while neither changes.
  double est_c0_ = -1.0;
  long est_sections_ = -1;
  SensitivityEstimate est_;
};

}  // namespace softarm
