// One static solve at a given load fraction, the building block of the adaptive load
// continuation in python/softarm/statics.py (issue 10, item 3).
#include "softarm/stepper.hpp"

#include <algorithm>
#include <cmath>

namespace softarm {

const SolveReport& Simulator::solve_static_at(double load_scale, Eigen::Matrix<double, 6, 1>& x,
                                              double max_turn, double* turn) {
  if (!std::isfinite(load_scale)) throw InvalidArgument("load_scale must be finite");
  if (!x.allFinite()) throw InvalidArgument("the guess of the base unknowns must be finite");
  if (!(max_turn > 0)) throw InvalidArgument("max_turn must be > 0 [rad]");
  ws_.c0 = ws_.c1 = ws_.c2 = ws_.d1 = 0.0;  // statics: no time history (3.3)
  ws_.c0_last_solve = 0.0;
  fill_caches();
  update_history(false);
  const double keep = ws_.load_scale;
  ws_.load_scale = load_scale;
  report_ = solver_->solve(ode_, x, true);
  ws_.load_scale = keep;
  // Largest rotation of a node frame against the committed shape. A solve that lands farther
  // away is not committed: a committed state also seeds the next solve's predictions (the
  // interior states of multiple shooting), and a distant equilibrium there misleads them.
  double worst = 0.0;
  if (report_.converged) {
    for (int j = 0; j < model_.n_nodes(); ++j) {
      const double c = 0.5 * ((ws_.cur.R[j].transpose() * ws_.trial.R[j]).trace() - 1.0);
      worst = std::max(worst, std::acos(std::min(1.0, std::max(-1.0, c))));
    }
  } else {
    worst = INFINITY;
  }
  if (turn) *turn = worst;
  if (report_.converged && worst <= max_turn) {
    commit(true);
    ws_.warm_start.restart(x);
    ws_.steps_since_rest = 0;
  }
  return report_;
}

}  // namespace softarm
