// Multiple shooting in arc length (shared/DESIGN.md 3.2): the rod is cut into M segments whose
// start states are unknowns, so each IVP spans L/M and the amplification exp(k L) of single
// shooting drops to exp(k L / M). Used where single shooting fails (soft arms, small dt).
//
// Per time step: the interior segment states are predicted from their last solutions (as the
// base unknowns are, warm_start.hpp), then Newton's method runs on the block-bidiagonal system
// with a banded LU of a difference Jacobian. The factorization is kept across steps (the
// Jacobian of a time step changes little from one step to the next) and refreshed when the
// iteration contracts slowly, when c0 or the sections change, or when asked to.
#pragma once
#include <memory>

#include "softarm/shooting.hpp"

namespace softarm {

struct MultipleShootingOptions {
  int segments = 0;       // M; 0 chooses about 5 intervals per segment, 2 <= M <= 8
  double tol = 1e-7;      // max-norm of the scaled residual (tip (3.7) and continuity)
  int max_iterations = 60;
};

// SolveReport::flag of MultipleShootingSolver: 0 converged, -1 no decrease along the Newton
// direction, -2 singular Jacobian, -3 iteration limit, -4 non-finite integration.
class MultipleShootingSolver : public BoundarySolver {
 public:
  explicit MultipleShootingSolver(const MultipleShootingOptions& opt = {});
  ~MultipleShootingSolver() override;
  MultipleShootingSolver(const MultipleShootingSolver&) = delete;
  MultipleShootingSolver& operator=(const MultipleShootingSolver&) = delete;

  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh_jacobian) override;

  // Record the last committed solution (ws.cur) for the prediction of the interior states when
  // this solver is not called every step (AutoSolver calls it at every solve). Idempotent
  // within a step.
  void observe(ArcLength& ode);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Single shooting first (fast); multiple shooting from the same guess when it fails. After a
// failure of single shooting in a time step, the next kMultipleFirst steps with the same c0 go
// straight to multiple shooting: single shooting fails from the amplification exp(k L), which
// depends on c0 (dt) and the rod more than on the step, and a failed single solve costs up to
// ~180 integrations. Single shooting is tried first again after that, so one hard step does not
// slow a whole run down.
class AutoSolver : public BoundarySolver {
 public:
  AutoSolver(const ShootingOptions& single, const MultipleShootingOptions& multiple)
      : single_(single), multiple_(multiple) {}
  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh) override {
    multiple_.observe(ode);
    const double c0 = ode.workspace().c0;
    if (c0 != mode_c0_) {
      mode_c0_ = c0;
      multiple_first_ = 0;
    }
    const Eigen::Matrix<double, 6, 1> x0 = x;
    SolveReport first;
    if (multiple_first_ > 0) {
      multiple_first_--;
      first = multiple_.solve(ode, x, fresh);
      if (first.converged) return first;
      x = x0;  // then single shooting, as a last resort
      return add(single_.solve(ode, x, true), first);
    }
    first = single_.solve(ode, x, fresh);
    if (first.converged) return first;
    x = x0;
    // Static solves too: the load continuation (statics.py) makes many solves at nearby loads,
    // and where single shooting fails on a soft arm its Newton iteration also wanders to
    // distant equilibria from good guesses (measured on the E = 5 kPa hanging arm).
    multiple_first_ = kMultipleFirst;
    return add(multiple_.solve(ode, x, fresh), first);
  }

 private:
  // The report of the last solver (its x and node states), with the work of both.
  static SolveReport add(SolveReport last, const SolveReport& before) {
    last.residual_evals += before.residual_evals;
    last.lane_passes += before.lane_passes;
    last.iterations += before.iterations;
    return last;
  }
  ShootingSolver single_;
  MultipleShootingSolver multiple_;
  static constexpr int kMultipleFirst = 200;
  double mode_c0_ = -1.0;
  int multiple_first_ = 0;  // solves left that start with multiple shooting
};

}  // namespace softarm
