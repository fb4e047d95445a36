// One static solve at a given load fraction, the building block of the adaptive load
// continuation in python/softarm/statics.py (issue 10, item 3).
#include "softarm/stepper.hpp"

#include <cmath>

namespace softarm {

const SolveReport& Simulator::solve_static_at(double load_scale, Eigen::Matrix<double, 6, 1>& x) {
  if (!std::isfinite(load_scale)) throw InvalidArgument("load_scale must be finite");
  if (!x.allFinite()) throw InvalidArgument("the guess of the base unknowns must be finite");
  ws_.c0 = ws_.c1 = ws_.c2 = ws_.d1 = 0.0;  // statics: no time history (3.3)
  ws_.c0_last_solve = 0.0;
  fill_caches();
  update_history(false);
  const double keep = ws_.load_scale;
  ws_.load_scale = load_scale;
  report_ = solver_->solve(ode_, x, true);
  ws_.load_scale = keep;
  if (report_.converged) {
    commit(true);
    ws_.warm_start.restart(x);
    ws_.steps_since_rest = 0;
  }
  return report_;
}

}  // namespace softarm
