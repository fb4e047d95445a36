#include "softarm/stepper.hpp"

#include "softarm/convergence_advice.hpp"

#include <cmath>
#include <sstream>
#include <utility>

namespace softarm {

Simulator::Simulator(const RodModel& model, double dt, double alpha,
                     std::unique_ptr<BoundarySolver> solver)
    : model_(model), ws_(model_), ode_(model_, ws_), solver_(std::move(solver)), dt_(dt), alpha_(alpha) {
  if (!(std::isfinite(dt) && dt > 0)) throw InvalidArgument("dt must be a positive finite time step [s]");
  if (!(std::isfinite(alpha) && alpha >= -0.5 && alpha <= 0.0))
    throw InvalidArgument("alpha (BDF-alpha parameter) must be in [-0.5, 0]");
  if (!solver_) solver_ = std::make_unique<ShootingSolver>();
  reset(0.0);
  save_state();  // sizes the substepping buffers once
}

void Simulator::reset(double t) {
  ws_.t = t;
  ws_.warm_start.restart(Eigen::Matrix<double, 6, 1>::Zero());
  const double keep = ws_.load_scale;
  ws_.load_scale = 0.0;  // the undeformed shape: no load, n = m = 0
  solve_static(1);
  ws_.load_scale = keep;
}

void Simulator::set_dim_scale(const std::vector<double>& scale) {
  if (static_cast<int>(scale.size()) != model_.n_nodes())
    throw InvalidArgument("dim_scale must have N+1 entries");
  for (double s : scale)
    if (!(std::isfinite(s) && s > 0)) throw InvalidArgument("dim_scale entries must be positive");
  ws_.dim_scale = scale;
  ws_.sections_dirty = true;
}

void Simulator::update_sections() {
  if (!ws_.sections_dirty) return;
  const int np = model_.n_points();
  for (int k = 0; k < np; ++k) {
    const int j = k / 2;
    const double sc = (k % 2 == 0) ? ws_.dim_scale[j] : 0.5 * (ws_.dim_scale[j] + ws_.dim_scale[j + 1]);
    ws_.sec[k] = model_.section(k, sc);
  }
  ws_.sections_dirty = false;
  ws_.sections_version++;
}

void Simulator::fill_caches() {
  update_sections();
  const double rho = model_.spec().rho;
  const double buoy = rho - ws_.env.fluid_density;
  ws_.has_drag = !ws_.env.drag.isZero(0.0);
  // What depends only on the sections and c0 is kept while neither changes.
  const bool same_sections = ws_.cache_c0 == ws_.c0 && ws_.cache_sections_version == ws_.sections_version;
  ws_.cache_c0 = ws_.c0;
  ws_.cache_sections_version = ws_.sections_version;
  const int np = model_.n_points();
  for (int k = 0; k < np; ++k) {
    const int j = k / 2;
    const bool mid = (k % 2 == 1);
    auto at = [&](const std::vector<Vec3>& a) -> Vec3 { return mid ? Vec3(0.5 * (a[j] + a[j + 1])) : a[j]; };
    const SectionProps& s = ws_.sec[k];
    PointCache& c = ws_.cache[k];
    if (!same_sections) {
      c.vstar = model_.v_star(k);
      c.ustar = model_.u_star(k);
      c.minv_se = (s.k_se + ws_.c0 * s.b_se).cwiseInverse();  // (3.8)
      c.minv_bt = (s.k_bt + ws_.c0 * s.b_bt).cwiseInverse();
      c.rho_a = rho * s.area;
      c.rho_j = rho * s.inertia;
    }
    // (3.22) gravity and buoyancy, plus the caller's distributed loads.
    c.f_body = buoy * s.area * ws_.env.gravity + at(ws_.f_ext);
    c.l_body = at(ws_.l_ext);
  }
}

void Simulator::update_history(bool dynamic) {
  const int ns = static_cast<int>(ws_.hist.size());
  const double c1 = ws_.c1, c2 = ws_.c2, d1 = ws_.d1;
  for (int i = 0; i < ns; ++i) {
    SlotHistory& h = ws_.hist[i];
    if (dynamic) {
      const SlotValues &x1 = ws_.slot_cur[i], &x2 = ws_.slot_prev[i];
      // The last stage of interval j sits at node j + 1: its d1 term takes that node's rate
      // (slot 4j + 4, the tip slot for j = N - 1). With a rate of its own, the trapezoidal rule
      // (d1 = -1) amplified a free period-2 rate mode there (docs/cosserat.md); d1 = 0 for BDF2.
      const SlotValues& xt = ws_.slot_rate[i % 4 == 3 ? i + 1 : i];
      // c0 v* + v_h with c0 + c1 + c2 = 0: only deviations from v*, u* enter.
      h.hv = c1 * x1.ev + c2 * x2.ev + d1 * xt.ev;
      h.hu = c1 * x1.eu + c2 * x2.eu + d1 * xt.eu;
      h.qh = c1 * x1.q + c2 * x2.q + d1 * xt.q;
      h.wh = c1 * x1.w + c2 * x2.w + d1 * xt.w;
    } else {
      h.hv.setZero();
      h.hu.setZero();
      h.qh.setZero();
      h.wh.setZero();
    }
    // (3.8): (K_se + c0 B_se)(v - v*) = R^T n - B_se (c0 v* + v_h), likewise u.
    const int k = Workspace::point_of_slot(i);
    const PointCache& c = ws_.cache[k];
    h.cv = -c.minv_se.cwiseProduct(ws_.sec[k].b_se.cwiseProduct(h.hv));
    h.cu = -c.minv_bt.cwiseProduct(ws_.sec[k].b_bt.cwiseProduct(h.hu));
  }
}

[[noreturn]] void Simulator::throw_failure(const char* what) const {
  // The advice speaks of the step that failed last: a substep of dt / k after a retry.
  FailureCase fc{what, solver_name_, segments_, report_, model_, ws_, attempt_dt_ > 0 ? attempt_dt_ : dt_, alpha_};
  std::ostringstream m;
  m << what << " did not converge at t = " << ws_.t << " s: scaled tip residual " << report_.residual
    << " after " << report_.iterations << " iterations (solver " << solver_name_ << ", flag "
    << report_.flag << ")";
  ConvergenceError e(m.str() + ". " + convergence_advice(fc), report_.residual);
  e.t = ws_.t;
  e.iterations = report_.iterations;
  e.flag = report_.flag;
  e.solver = solver_name_;
  e.advice = convergence_advice(fc);
  throw e;
}

void Simulator::commit(bool at_rest) {
  const int ns = static_cast<int>(ws_.hist.size());
  for (int i = 0; i < ns; ++i) {
    SlotValues& tr = ws_.slot_trial[i];
    SlotValues& rate = ws_.slot_rate[i];
    if (at_rest) {
      tr.q.setZero();
      tr.w.setZero();
      rate = SlotValues{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
      ws_.slot_prev[i] = tr;
    } else {
      // (3.3): X_t = c0 X + X_h at the new step.
      const SlotHistory& h = ws_.hist[i];
      rate = SlotValues{ws_.c0 * tr.ev + h.hv, ws_.c0 * tr.eu + h.hu, ws_.c0 * tr.q + h.qh,
                        ws_.c0 * tr.w + h.wh};
    }
  }
  if (at_rest) {
    for (auto& q : ws_.trial.q) q.setZero();
    for (auto& w : ws_.trial.w) w.setZero();
  } else {
    std::swap(ws_.slot_prev, ws_.slot_cur);  // with the next swap: prev <- cur <- trial
  }
  std::swap(ws_.slot_cur, ws_.slot_trial);  // the old prev becomes scratch for the next solve
  std::swap(ws_.cur, ws_.trial);
}

bool Simulator::attempt(double h, bool startup) {
  attempt_dt_ = h;
  // BDF-alpha coefficients (Till et al. 2019); alpha = 0 gives (3.3). The first step after rest
  // of a two-step formula is an implicit Euler step; the trapezoidal rule (alpha = -0.5) needs
  // only X and X_t, which are exact at rest.
  if (startup && alpha_ != -0.5) {
    ws_.c0 = 1.0 / h;
    ws_.c1 = -1.0 / h;
    ws_.c2 = 0.0;
    ws_.d1 = 0.0;
  } else {
    ws_.c0 = (1.5 + alpha_) / (h * (1.0 + alpha_));
    ws_.c1 = -2.0 / h;
    ws_.c2 = (0.5 + alpha_) / (h * (1.0 + alpha_));
    ws_.d1 = alpha_ / (1.0 + alpha_);
  }
  const double t_old = ws_.t;
  ws_.t = t_old + h;
  ws_.load_scale = 1.0;
  fill_caches();
  update_history(true);
  for (NodeTerm* term : ode_.terms) term->begin_step(ws_.t, ws_.c0);

  // Warm start: predicted from the last solutions (warm_start.hpp).
  Eigen::Matrix<double, 6, 1> x = ws_.warm_start.guess();
  // A new BDF coefficient changes the Jacobian completely (e.g. static -> dynamic).
  const bool new_c0 = ws_.c0 != ws_.c0_last_solve;
  ws_.c0_last_solve = ws_.c0;
  report_ = solver_->solve(ode_, x, new_c0);
  if (!report_.converged) {
    x = ws_.warm_start.last();
    const SolveReport first = report_;
    report_ = solver_->solve(ode_, x, true);
    report_.residual_evals += first.residual_evals;
    report_.lane_passes += first.lane_passes;
    report_.jacobian_updates += first.jacobian_updates;
  }
  if (!report_.converged) {
    ws_.t = t_old;
    return false;
  }
  commit(false);
  ws_.warm_start.accept(x);
  ws_.steps_since_rest++;
  return true;
}

void Simulator::set_max_substeps(int k) {
  if (k < 1) throw InvalidArgument("max_substeps must be >= 1 (1: no substepping)");
  max_substeps_ = k;
}

namespace {
// What a substepped step restores: Workspace -> Simulator::Saved or back.
template <class From, class To>
void copy_committed(const From& f, To& t) {
  t.slot_cur = f.slot_cur;
  t.slot_prev = f.slot_prev;
  t.slot_rate = f.slot_rate;
  t.cur = f.cur;
  t.t = f.t;
  t.steps_since_rest = f.steps_since_rest;
  t.warm_start = f.warm_start;
  t.c0_last_solve = f.c0_last_solve;
}
}  // namespace

void Simulator::save_state() { copy_committed(ws_, saved_); }

void Simulator::restore_state() { copy_committed(saved_, ws_); }

const SolveReport& Simulator::step() {
  if (attempt(dt_, ws_.steps_since_rest == 0)) return report_;
  SolveReport failed = report_;
  if (max_substeps_ > 1) {
    save_state();
    for (int k = 2; k <= max_substeps_; k *= 2) {
      int evals = 0, iters = 0;
      bool ok = true;
      for (int i = 0; i < k && ok; ++i) {
        ok = attempt(dt_ / k, i == 0);
        evals += report_.residual_evals;
        iters += report_.iterations;
      }
      if (ok) {
        // Continue at dt: the BDF formula needs the state one dt back, which is t_n.
        ws_.slot_prev = saved_.slot_cur;
        ws_.t = saved_.t + dt_;  // without the rounding of k additions
        ws_.steps_since_rest = saved_.steps_since_rest + 1;
        ws_.warm_start.restart(ws_.warm_start.last());
        report_.residual_evals = evals;
        report_.iterations = iters;
        report_.substeps = k;
        return report_;
      }
      failed = report_;
      restore_state();
    }
  }
  report_ = failed;
  throw_failure("time step");
}

const SolveReport& Simulator::solve_static(int continuation_steps) {
  if (continuation_steps < 1) throw InvalidArgument("continuation_steps must be >= 1");
  ws_.c0 = ws_.c1 = ws_.c2 = ws_.d1 = 0.0;
  ws_.c0_last_solve = 0.0;
  fill_caches();
  update_history(false);
  const double target = ws_.load_scale;
  const double start = 0.0;
  Eigen::Matrix<double, 6, 1> x = ws_.warm_start.next_or_last();
  int evals = 0, passes = 0;
  for (int i = 1; i <= continuation_steps; ++i) {
    ws_.load_scale = start + (target - start) * i / continuation_steps;
    if (continuation_steps > 1 && i == 1) x.setZero();
    report_ = solver_->solve(ode_, x, true);
    evals += report_.residual_evals;
    passes += report_.lane_passes;
    if (!report_.converged) {
      ws_.load_scale = target;
      throw_failure("static solve");
    }
  }
  ws_.load_scale = target;
  report_.residual_evals = evals;
  report_.lane_passes = passes;
  commit(true);
  ws_.warm_start.restart(x);
  ws_.steps_since_rest = 0;
  return report_;
}

double Simulator::kinetic_energy() const {
  // Trapezoidal rule over the nodes: 1/2 rho A q.q + 1/2 w.(rho J) w.
  const int nn = model_.n_nodes();
  double e = 0.0;
  for (int j = 0; j < nn; ++j) {
    const PointCache& c = ws_.cache[2 * j];
    const double ej = 0.5 * c.rho_a * ws_.cur.q[j].squaredNorm() +
                      0.5 * ws_.cur.w[j].dot(c.rho_j.cwiseProduct(ws_.cur.w[j]));
    e += (j == 0 || j == nn - 1 ? 0.5 : 1.0) * ej;
  }
  e *= model_.ds();
  e += 0.5 * ws_.tip.mass * ws_.cur.q[nn - 1].squaredNorm();
  return e;
}

double Simulator::elastic_energy() const {
  const int nn = model_.n_nodes();
  double e = 0.0;
  if (report_.staggered) {  // the staggered scheme's strains live at the midpoints (slot 4 j + 1)
    for (int i = 0; i + 1 < nn; ++i) {
      const SectionProps& s = ws_.sec[2 * i + 1];
      const SlotValues& sv = ws_.slot_cur[4 * i + 1];
      e += 0.5 * sv.ev.dot(s.k_se.cwiseProduct(sv.ev)) + 0.5 * sv.eu.dot(s.k_bt.cwiseProduct(sv.eu));
    }
    return e * model_.ds();
  }
  for (int j = 0; j < nn; ++j) {
    const SectionProps& s = ws_.sec[2 * j];
    const SlotValues& sv = ws_.slot_cur[j < nn - 1 ? 4 * j : 4 * (nn - 1)];
    const Vec3& dv = sv.ev;
    const Vec3& du = sv.eu;
    const double ej = 0.5 * dv.dot(s.k_se.cwiseProduct(dv)) + 0.5 * du.dot(s.k_bt.cwiseProduct(du));
    e += (j == 0 || j == nn - 1 ? 0.5 : 1.0) * ej;
  }
  return e * model_.ds();
}

}  // namespace softarm
