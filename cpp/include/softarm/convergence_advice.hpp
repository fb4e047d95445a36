// The advice a ConvergenceError carries: derived from the case (solver, dt, rod), so that it
// says what can help this failure rather than a fixed list (issue 10, item 6).
#pragma once
#include <string>

#include "softarm/rod_model.hpp"
#include "softarm/shooting.hpp"
#include "softarm/workspace.hpp"

namespace softarm {

struct FailureCase {
  const char* what;           // "time step" or "static solve"
  const std::string& solver;  // boundary solver name
  const SolveReport& report;
  const RodModel& model;
  const Workspace& ws;
  double dt, alpha;
};

// Single shooting's error amplification exponents k L at the base section for the step's c0:
// bending k = (rho A c0^2 / (E I (1 + c0 tau)))^(1/4), shear k = c0 sqrt(rho / (kappa G (1 + c0 tau))).
// Both are 0 for a static solve (c0 = 0).
void shooting_amplification(const FailureCase& fc, double& kl_bending, double& kl_shear);

std::string convergence_advice(const FailureCase& fc);

}  // namespace softarm
