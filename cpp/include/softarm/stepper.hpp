// Time stepper: BDF-alpha in time (3.3), boundary-value solve in arc length per step (Alg. 4).
#pragma once
#include <cmath>
#include <memory>
#include <string>

#include "softarm/shooting.hpp"

namespace softarm {

class Simulator {
 public:
  // dt [s] > 0; alpha in [-0.5, 0]: alpha = 0 is BDF2 (3.3), alpha = -0.5 the trapezoidal rule.
  Simulator(const RodModel& model, double dt, double alpha,
            std::unique_ptr<BoundarySolver> solver = nullptr);

  const RodModel& model() const { return model_; }
  Workspace& workspace() { return ws_; }
  const Workspace& workspace() const { return ws_; }
  double dt() const { return dt_; }
  double alpha() const { return alpha_; }
  double time() const { return ws_.t; }
  const SolveReport& last_report() const { return report_; }
  double force_scale() const { return ode_.force_scale(); }
  double moment_scale() const { return ode_.moment_scale(); }

  void add_term(NodeTerm* term) { ode_.terms.push_back(term); }
  int n_terms() const { return static_cast<int>(ode_.terms.size()); }
  void clear_terms() { ode_.terms.clear(); }

  // Advance one step of dt. A step whose solve fails is retried in 2, 4, .. up to
  // max_substeps() substeps of dt / k (the first by implicit Euler, or the trapezoidal rule
  // when alpha = -0.5, the rest by the BDF-alpha formula at dt / k); the report's `substeps`
  // says how many were needed. Throws ConvergenceError (state unchanged) if all fail.
  const SolveReport& step();
  // 1 turns substepping off; the default is kDefaultMaxSubsteps.
  void set_max_substeps(int k);
  int max_substeps() const { return max_substeps_; }
  static constexpr int kDefaultMaxSubsteps = 8;
  // Static equilibrium under the current loads, reached by `continuation_steps` load
  // increments; the rod is then at rest (the next step starts the time history afresh).
  const SolveReport& solve_static(int continuation_steps = 1);
  // One static solve at `load_scale` x the current loads from the scaled base unknowns x
  // (in: guess, out: solution); commits the state (at rest) only when it converges and no node
  // frame turns by more than max_turn [rad] against the committed one (the turn is returned in
  // *turn, inf if not converged). Does not throw on non-convergence: the load continuation of
  // softarm/statics.py drives it.
  const SolveReport& solve_static_at(double load_scale, Eigen::Matrix<double, 6, 1>& x,
                                     double max_turn = INFINITY, double* turn = nullptr);
  // Name of the boundary solver and its multiple-shooting segments option (0: automatic), for
  // error messages ("auto", "shooting", ...).
  void set_solver_name(const std::string& name, int segments = 0) {
    solver_name_ = name;
    segments_ = segments;
  }
  int segments_option() const { return segments_; }
  const std::string& solver_name() const { return solver_name_; }
  // Section size per node relative to the reference (area scales with its square).
  void set_dim_scale(const std::vector<double>& scale);
  // Reset to the undeformed rod at rest at time t.
  void reset(double t = 0.0);

  // Time derivatives of v, u at node j (from the node's slot), for outputs.
  Vec3 v_t(int j) const { return ws_.slot_rate[j < model_.N() ? 4 * j : 4 * model_.N()].ev; }
  Vec3 u_t(int j) const { return ws_.slot_rate[j < model_.N() ? 4 * j : 4 * model_.N()].eu; }

  double kinetic_energy() const;  // [J], including the tip mass
  double elastic_energy() const;  // [J] over the nodes (trapezoidal rule), or the midpoints after a staggered solve

 private:
  void update_sections();
  void fill_caches();
  void update_history(bool dynamic);  // (3.3) history terms; zero for a static solve
  void commit(bool at_rest);
  [[noreturn]] void throw_failure(const char* what) const;
  // One step of size h (startup: a one-step formula); false (t restored) if the solve fails.
  bool attempt(double h, bool startup);
  double attempt_dt_ = 0;  // the step length of the last attempt (dt, or dt / k in substeps)
  void save_state();
  void restore_state();

  RodModel model_;
  Workspace ws_;
  ArcLength ode_;
  std::unique_ptr<BoundarySolver> solver_;
  double dt_, alpha_;
  SolveReport report_;
  std::string solver_name_ = "shooting";
  int segments_ = 0;
  int max_substeps_ = kDefaultMaxSubsteps;
  // The committed state before a substepped step (preallocated: copies do not allocate).
  // The fields carry the Workspace's names, so one copy serves both directions.
  struct Saved {
    std::vector<SlotValues> slot_cur, slot_prev, slot_rate;
    NodeStates cur;
    double t = 0;
    long steps_since_rest = 0;
    WarmStart warm_start;
    double c0_last_solve = 0;
  } saved_;
};

}  // namespace softarm
