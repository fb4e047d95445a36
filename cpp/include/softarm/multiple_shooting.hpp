// Multiple shooting in arc length (shared/DESIGN.md 3.2): the rod is cut into M segments whose
// start states are unknowns, so each IVP spans L/M and the amplification exp(k L) of single
// shooting drops to exp(k L / M). Used where single shooting fails (soft arms, small dt).
#pragma once
#include <memory>

#include "softarm/shooting.hpp"

namespace softarm {

struct MultipleShootingOptions {
  int segments = 0;       // M; 0 chooses about 5 intervals per segment, 2 <= M <= 8
  double tol = 1e-7;      // max-norm of the scaled residual
  int max_iterations = 60;
};

class MultipleShootingSolver : public BoundarySolver {
 public:
  explicit MultipleShootingSolver(const MultipleShootingOptions& opt = {});
  ~MultipleShootingSolver() override;
  MultipleShootingSolver(const MultipleShootingSolver&) = delete;
  MultipleShootingSolver& operator=(const MultipleShootingSolver&) = delete;

  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh_jacobian) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Single shooting first (fast); multiple shooting from the same guess when it fails.
class AutoSolver : public BoundarySolver {
 public:
  AutoSolver(const ShootingOptions& single, const MultipleShootingOptions& multiple)
      : single_(single), multiple_(multiple) {}
  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh) override {
    const Eigen::Matrix<double, 6, 1> x0 = x;
    SolveReport r = single_.solve(ode, x, fresh);
    if (r.converged) return r;
    x = x0;
    SolveReport m = multiple_.solve(ode, x, true);
    m.residual_evals += r.residual_evals;
    m.lane_passes += r.lane_passes;
    m.iterations += r.iterations;
    return m;
  }

 private:
  ShootingSolver single_;
  MultipleShootingSolver multiple_;
};

}  // namespace softarm
