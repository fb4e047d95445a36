// Boundary-value solvers for one time step. The interface lets a later solver (multiple
// shooting / collocation, shared/DESIGN.md 3.2) replace single shooting without touching
// the stepper.
#pragma once
#include <memory>

#include "softarm/arclength.hpp"

namespace softarm {

// The boundary-value method that produced a solution (AutoSolver picks one per step).
enum class SolveMethod { Shooting = 0, MultipleShooting = 1, Collocation = 2 };

struct SolveReport {
  bool converged = false;
  int iterations = 0;       // nonlinear iterations
  int residual_evals = 0;   // arc-length integrations
  int lane_passes = 0;      // side-by-side integrations of several guesses (residual_lanes)
  double residual = 0.0;    // max-norm of the scaled tip residual at the returned point
  int flag = 0;             // solver-specific status (KINSOL return flag)
  SolveMethod method = SolveMethod::Shooting;
  int segments = 1;         // shooting segments (N for collocation: one interval per segment)
  double sensitivity = 0;   // AutoSolver's estimate of lambda L, the exponent of exp(lambda L)
  int substeps = 1;         // the step was taken in this many substeps (Simulator)
  int jacobian_updates = 0; // collocation: Jacobians taken and factorized in this solve
  bool trapezoidal = false; // collocation with the trapezoidal rule in arc length (else RK4)
  bool staggered = false;   // collocation with the staggered scheme in arc length
};

class BoundarySolver {
 public:
  virtual ~BoundarySolver() = default;
  // Solve for the scaled base unknowns x (in: guess, out: solution). On return the node
  // states of ws.trial correspond to x when report.converged.
  virtual SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh_jacobian) = 0;
};

// How the shooting Jacobian is obtained. Difference quotients are always integrated side by side
// (ArcLength::residual_lanes: 3 perturbed guesses and the base point per pass).
enum class ShootingJacobian {
  // A fresh difference Jacobian at the first iterate of every solve (fused with that iterate's
  // residual), Broyden updates within the solve. With the warm-start predictor a step then
  // needs about one Newton iteration. The default.
  FreshEachSolve,
  // Broyden updates carried across solves; a difference Jacobian only after a solve needed
  // more than `refresh_after` iterations, every `refresh_every` solves, or after a failure.
  Broyden,
};

struct ShootingOptions {
  double tol = 1e-7;       // max-norm of the scaled residual (force / (E I / L^2), moment / (E I / L))
  int max_iterations = 60;
  ShootingJacobian jacobian = ShootingJacobian::FreshEachSolve;
  int refresh_after = 5;   // Broyden: iterations after which the next solve refreshes the Jacobian
  int refresh_every = 0;   // Broyden: also refresh every this many solves (0: never)
};

// Standard shooting method (Algorithm 4, line 3) on n(0), m(0), solved by KINSOL's Newton
// iteration (full steps, then a line search if they fail) from the warm-start guess, on a
// difference Jacobian (ShootingJacobian) updated by Broyden's secant formula.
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
