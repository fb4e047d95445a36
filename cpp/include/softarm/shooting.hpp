// Boundary-value solvers for one time step. The interface lets a later solver (multiple
// shooting / collocation, shared/DESIGN.md 3.2) replace single shooting without touching
// the stepper.
#pragma once
#include <memory>

#include "softarm/arclength.hpp"

namespace softarm {

struct SolveReport {
  bool converged = false;
  int iterations = 0;       // nonlinear iterations
  int residual_evals = 0;   // arc-length integrations
  double residual = 0.0;    // max-norm of the scaled tip residual at the returned point
  int flag = 0;             // solver-specific status (KINSOL return flag)
};

class BoundarySolver {
 public:
  virtual ~BoundarySolver() = default;
  // Solve for the scaled base unknowns x (in: guess, out: solution). On return the node
  // states of ws.trial correspond to x when report.converged.
  virtual SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh_jacobian) = 0;
};

struct ShootingOptions {
  double tol = 1e-7;       // max-norm of the scaled residual (force / (E I / L^2), moment / (E I / L))
  int max_iterations = 60;
  // Jacobian model handed to KINSOL's Newton iteration: Broyden secant updates of a
  // forward-difference Jacobian that is kept across time steps (no extra integrations per
  // iteration); a fresh difference Jacobian when a step needed many iterations or failed.
  bool broyden = true;
  int refresh_after = 5;   // iterations after which the next step refreshes the Jacobian
  int refresh_every = 0;   // also refresh every this many solves (0: never)
};

// Standard shooting method (Algorithm 4, line 3) on n(0), m(0), solved by KINSOL's Newton
// iteration (full steps, then a line search if they fail), warm-started from the previous step,
// on a Jacobian that is updated by Broyden's secant formula between difference-quotient refreshes.
class ShootingSolver : public BoundarySolver {
 public:
  explicit ShootingSolver(const ShootingOptions& opt = {});
  ~ShootingSolver() override;
  ShootingSolver(const ShootingSolver&) = delete;
  ShootingSolver& operator=(const ShootingSolver&) = delete;

  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh_jacobian) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softarm
