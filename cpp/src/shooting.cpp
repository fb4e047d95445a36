#include "softarm/shooting.hpp"

#include <memory>

#include "kinsol_newton.hpp"

#include <algorithm>
#include <cmath>

namespace softarm {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

struct ShootingSolver::Impl {
  ShootingOptions opt;
  SUNContext ctx = nullptr;
  std::unique_ptr<KinsolNewton> kin;
  ArcLength* ode = nullptr;
  // The last scalar integration (the only kind that records node states) and its residual.
  Vec6 last_x = Vec6::Constant(NAN), last_r;
  int evals = 0, lane_passes = 0;
  // Jacobian model: valid once a difference Jacobian was taken; (u_prev, f_prev) is the
  // previous point of this solve for the secant update.
  Mat6 jm = Mat6::Zero();
  bool jm_valid = false, need_fd = true, have_prev = false;
  int solves_since_fd = 0;
  bool fd_this_solve = false;
  Vec6 u_prev, f_prev;
  // A difference Jacobian taken together with the first residual of a solve, at pend_x.
  Mat6 pend = Mat6::Zero();
  bool pend_valid = false;
  Vec6 pend_x;
  bool first_eval = true;
  // Fuse the first residual with the Jacobian unless the guesses are often converged already
  // (a caller that knows the base wrench, a rod come to rest): then one scalar integration is
  // all such a step needs. With a pass of 4 lanes costing about 1.33 scalar integrations, fusing
  // pays while fewer than about 40 % of the guesses converge; guess_ok is a running mean.
  double guess_ok = 0.0;
  bool fuse_first() const { return guess_ok < 0.4; }

  static double fd_step(double x) { return 1.5e-8 * std::max(1.0, std::fabs(x)); }

  // F(x) (lane 0) and the forward-difference columns c0 .. c0 + nc - 1 in one lane pass; each
  // pass differences against its own base lane, so every column sees the same arithmetic.
  static constexpr int kPerPass = std::min(6, ArcLength::kMaxLanes - 1);
  bool lane_pass(const double* x, int c0, int nc, double* f) {
    Eigen::Matrix<double, 6, ArcLength::kMaxLanes> X, F;
    X.colwise() = Eigen::Map<const Vec6>(x);
    for (int i = 0; i < nc; ++i) X(c0 + i, i + 1) += fd_step(x[c0 + i]);
    lane_passes++;
    const bool ok = ode->residual_lanes(X.data(), F.data(), nc + 1);
    for (int i = 0; i < nc; ++i) pend.col(c0 + i) = (F.col(i + 1) - F.col(0)) / fd_step(x[c0 + i]);
    if (f)
      for (int i = 0; i < 6; ++i) f[i] = F(i, 0);
    return ok;
  }
  // The difference columns from `c0` on, in as few passes as the lane width allows.
  bool columns_from(const double* x, int c0) {
    for (int c = c0; c < 6; c += kPerPass)
      if (!lane_pass(x, c, std::min(kPerPass, 6 - c), nullptr)) return false;
    return true;
  }

  bool scalar_residual(const double* x, double* f) {
    evals++;
    last_x = Eigen::Map<const Vec6>(x);
    const bool ok = ode->residual(x, f);
    last_r = Eigen::Map<const Vec6>(f);
    return ok;
  }

  static int residual_cb(N_Vector uu, N_Vector ff, void* data) {
    auto* self = static_cast<Impl*>(data);
    const double* x = N_VGetArrayPointer(uu);
    double* f = N_VGetArrayPointer(ff);
    const bool first = self->first_eval;
    self->first_eval = false;
    bool ok;
    const bool fresh = self->opt.jacobian == ShootingJacobian::FreshEachSolve || self->need_fd;
    if (first && fresh && self->fuse_first()) {
      ok = self->lane_pass(x, 0, kPerPass, f);
      // KINSOL accepts an initial guess at 0.01 tol: then the rest of the Jacobian is not needed
      // (the solver integrates x once more to record the node states).
      if (ok && Eigen::Map<const Vec6>(f).lpNorm<Eigen::Infinity>() > 0.01 * self->opt.tol) {
        ok = self->columns_from(x, kPerPass);
        self->pend_valid = ok;
        self->pend_x = Eigen::Map<const Vec6>(x);
      }
    } else {
      ok = self->scalar_residual(x, f);
    }
    // A non-finite integration is a recoverable error: KINSOL backtracks the step.
    return ok ? 0 : 1;
  }

  // Called by KINSOL at every Newton iteration (max setup calls = 1).
  static int jac_cb(N_Vector uu, N_Vector fu, SUNMatrix Jm, void* data, N_Vector, N_Vector) {
    auto* self = static_cast<Impl*>(data);
    const Eigen::Map<const Vec6> u0(N_VGetArrayPointer(uu)), f0(N_VGetArrayPointer(fu));
    const bool fresh = self->opt.jacobian == ShootingJacobian::FreshEachSolve && !self->fd_this_solve;
    bool took_fd = false;
    if (self->pend_valid && self->pend_x == u0) {
      self->jm = self->pend;
      took_fd = true;
    } else if (fresh || self->need_fd || !self->jm_valid) {
      // Forward differences of the tip residual in the scaled base unknowns.
      if (!self->columns_from(u0.data(), 0)) return 1;
      self->jm = self->pend;
      took_fd = true;
    } else if (self->have_prev) {
      // Broyden's (good) update from the previous iterate of this solve.
      const Vec6 s = u0 - self->u_prev, y = f0 - self->f_prev;
      const double ss = s.squaredNorm();
      if (ss > 0) self->jm += (y - self->jm * s) * (s.transpose() / ss);
    }
    if (took_fd) {
      self->jm_valid = true;
      self->need_fd = false;
      self->fd_this_solve = true;
    }
    self->pend_valid = false;
    self->u_prev = u0;
    self->f_prev = f0;
    self->have_prev = true;
    for (int jcol = 0; jcol < 6; ++jcol) {
      double* col = SUNDenseMatrix_Column(Jm, jcol);
      for (int i = 0; i < 6; ++i) col[i] = self->jm(i, jcol);
    }
    return 0;
  }

  explicit Impl(const ShootingOptions& o) : opt(o) {
    SUNContext_Create(nullptr, &ctx);
    kin = std::make_unique<KinsolNewton>(ctx, 6, residual_cb, jac_cb, this, opt.tol, opt.max_iterations);
  }
  ~Impl() {
    kin.reset();
    SUNContext_Free(&ctx);
  }

  int run(bool fresh, bool line_search, const Vec6& x0, long* iters) {
    double* ud = kin->data();
    for (int i = 0; i < 6; ++i) ud[i] = x0[i];
    if (fresh) need_fd = true;
    have_prev = false;  // the residual changed with the step: no secant pair across steps
    first_eval = true;
    pend_valid = false;
    return kin->solve(line_search, iters);
  }
};

ShootingSolver::ShootingSolver(const ShootingOptions& opt) : impl_(new Impl(opt)) {}
ShootingSolver::~ShootingSolver() = default;

SolveReport ShootingSolver::solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh) {
  Impl& s = *impl_;
  s.ode = &ode;
  s.evals = 0;
  s.lane_passes = 0;
  s.last_x.setConstant(NAN);  // the residual changed: nothing recorded for this solve yet
  s.fd_this_solve = false;
  const Vec6 x0 = x;
  long iters = 0, total_iters = 0;
  int flag = 0;
  bool ok = false;
  // Full Newton (or Broyden) steps first; then a fresh difference Jacobian; then a line search.
  // Plain steps often succeed where the line search stalls on this ill-conditioned residual.
  const bool plan_fresh[3] = {fresh, true, true};
  const bool plan_ls[3] = {false, false, true};
  for (int attempt = 0; attempt < 3 && !ok; ++attempt) {
    if (attempt == 1 && fresh) continue;  // attempt 0 already had a fresh Jacobian
    flag = s.run(plan_fresh[attempt], plan_ls[attempt], x0, &iters);
    total_iters += iters;
    ok = KinsolNewton::ok(flag);
  }
  s.guess_ok = 0.8 * s.guess_ok + 0.2 * (ok && total_iters == 0 ? 1.0 : 0.0);
  s.solves_since_fd = s.fd_this_solve ? 0 : s.solves_since_fd + 1;
  if (s.opt.jacobian == ShootingJacobian::Broyden &&
      (total_iters > s.opt.refresh_after || (s.opt.refresh_every > 0 && s.solves_since_fd >= s.opt.refresh_every)))
    s.need_fd = true;
  if (!ok) s.need_fd = true;
  const double* ud = s.kin->data();
  for (int i = 0; i < 6; ++i) x[i] = ud[i];

  SolveReport rep;
  rep.flag = flag;
  rep.iterations = static_cast<int>(total_iters);
  // The recorded node states must belong to the returned point; the last evaluation usually
  // is that point, otherwise (a Jacobian update came last) integrate once more.
  if (!(s.last_x == x)) {
    Vec6 r;
    ode.residual(x.data(), r.data());
    s.last_r = r;
    s.evals++;
  }
  double rmax = 0;
  for (int i = 0; i < 6; ++i)
    rmax = std::max(rmax, std::isfinite(s.last_r[i]) ? std::fabs(s.last_r[i]) : INFINITY);
  rep.residual_evals = s.evals;
  rep.lane_passes = s.lane_passes;
  rep.residual = rmax;
  rep.converged = ok && rmax <= 10 * s.opt.tol;
  return rep;
}

}  // namespace softarm
