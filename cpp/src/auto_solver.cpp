#include "softarm/auto_solver.hpp"

#include <algorithm>

#include "softarm/solver_choice.hpp"

namespace softarm {

namespace {

// The report of the last solver (its x and node states), with the work of those before it.
SolveReport add(SolveReport last, const SolveReport& before) {
  last.residual_evals += before.residual_evals;
  last.lane_passes += before.lane_passes;
  last.iterations += before.iterations;
  last.jacobian_updates += before.jacobian_updates;
  return last;
}

}  // namespace

SolveReport AutoSolver::solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh) {
  const Workspace& ws = ode.workspace();
  const int N = ode.model().N();
  const Eigen::Matrix<double, 6, 1> x0 = x;
  if (ws.c0 == 0.0) {  // static: the load, not c0, makes it hard
    keep_left_ = 0;
    trapezoidal_run_ = false;
    collocation_.set_scheme(ArcLengthScheme::RK4);
    collocation_.set_jacobian_stride(1);
    SolveReport r = single_.solve(ode, x, fresh);
    if (r.converged) return r;
    x = x0;
    r = add(multiple_.solve(ode, x, fresh), r);
    if (r.converged) return r;
    x = x0;
    collocation_.set_segments(N);
    return add(collocation_.solve(ode, x, true), r);
  }
  if (ws.c0 != est_c0_ || ws.sections_version != est_sections_) {
    est_ = estimate_sensitivity(ode.model(), ws);
    est_c0_ = ws.c0;
    est_sections_ = ws.sections_version;
  }
  const SensitivityEstimate& est = est_;
  if (ws.c0 != keep_c0_) keep_left_ = 0;
  // A term that prescribes the internal wrench's derivative everywhere (the inverse-dynamics
  // tracking law) removes what makes shooting stiff: single shooting first, as Algorithm 4.
  // The passive rod's estimate does not apply (docs/cosserat_tracking.md).
  const bool prescribed = ode.terms.size() == 1 && ode.terms[0]->prescribes_wrench();
  int M = prescribed ? 1 : choose_segments(est.exponent, N);
  if (keep_left_ > 0) {
    keep_left_--;
    M = std::max(M, keep_segments_);
  }
  // The collocation's prediction history (copies of the segment starts) is kept while it is in
  // use; single shooting's steps do not pay for it.
  if (collocation_last_) collocation_.observe(ode);
  // Over all nodes: the staggered scheme, whose grid-scale waves keep a finite frequency (the
  // box scheme's period-2 mode grew on soft arms at small dt: docs/cosserat.md); the box
  // scheme where node terms are attached, which the staggered scheme does not take.
  auto trapezoidal = [&](const SolveReport& before) {
    collocation_.set_scheme(ode.terms.empty() ? ArcLengthScheme::Staggered : ArcLengthScheme::Trapezoidal);
    collocation_.observe(ode);
    x = x0;
    SolveReport t = add(collocation_.solve(ode, x, fresh), before);
    if (t.converged) trapezoidal_run_ = true;
    collocation_last_ = true;
    t.sensitivity = est.exponent;
    return t;
  };
  // The trapezoidal rule in time (d1 = -1) maps the RK4 stage-slot scheme's spurious real
  // eigenvalues just outside the unit circle; collocation over all nodes (the staggered scheme,
  // the box scheme with node terms) has none (docs/cosserat.md).
  const bool trapezoidal_in_time = ws.d1 == -1.0;
  if (!prescribed && (trapezoidal_run_ || trapezoidal_in_time || est.per_interval > kTrapezoidalPerInterval))
    return trapezoidal(SolveReport{});
  collocation_.set_scheme(ArcLengthScheme::RK4);
  SolveReport r;
  r.converged = false;
  bool tried = false;
  for (int attempt = 0; attempt < 3; ++attempt) {
    if (tried) {
      const int more = attempt == 1 ? std::min(std::max(4 * M, 2), N) : N;
      if (more <= M && attempt == 2) break;
      if (more == M) continue;
      M = more;
      keep_c0_ = ws.c0;  // remember the count that was needed
      keep_left_ = kKeep;
      keep_segments_ = M;
      x = x0;
    }
    tried = true;
    SolveReport a;
    if (M == 1) {
      a = single_.solve(ode, x, fresh);
    } else {
      collocation_.set_segments(M);
      // A retry takes the full-step difference Jacobian.
      collocation_.set_jacobian_stride(attempt == 0 ? choose_jacobian_stride(est.per_interval) : 1);
      collocation_.observe(ode);
      a = collocation_.solve(ode, x, fresh);
    }
    r = attempt == 0 ? a : add(a, r);
    if (r.converged) break;
  }
  if (!r.converged) return trapezoidal(r);
  collocation_last_ = r.method == SolveMethod::Collocation;
  r.sensitivity = est.exponent;
  return r;
}

}  // namespace softarm
