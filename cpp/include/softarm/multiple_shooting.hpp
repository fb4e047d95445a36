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
  // Use M segments from the next solve on (0: MultipleShootingOptions::segments). Changing M
  // reallocates the solver's buffers once.
  void set_segments(int M);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softarm
