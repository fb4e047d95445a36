#include "softarm/multiple_shooting.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "kinsol_newton.hpp"

namespace softarm {
namespace {

constexpr int kZ = 18;  // interior unknowns per shooting node: p, theta, n, m, q, w

Mat3 expso3(const Vec3& th) {  // Rodrigues' formula
  const double a = th.norm();
  const Mat3 K = hat(th);
  if (a < 1e-12) return Mat3::Identity() + K;
  return Mat3::Identity() + (std::sin(a) / a) * K + ((1 - std::cos(a)) / (a * a)) * K * K;
}

Vec3 vee_skew(const Mat3& A) {  // 0.5 vee(A - A^T): small-angle rotation error
  return 0.5 * Vec3(A(2, 1) - A(1, 2), A(0, 2) - A(2, 0), A(1, 0) - A(0, 1));
}

}  // namespace

struct MultipleShootingSolver::Impl {
  MultipleShootingOptions opt;
  SUNContext ctx = nullptr;
  std::unique_ptr<KinsolNewton> kin;
  int n = 0, M = 0, N = 0;
  std::vector<int> jb;         // segment boundaries (node indices), M + 1 entries
  std::vector<Mat3> Rbar;      // reference rotations of the interior shooting nodes
  std::vector<State> y_end;    // end states of the segments at the last residual evaluation
  Eigen::VectorXd sc;          // unknown/residual scales per component (physical = sc * scaled)
  ArcLength* ode = nullptr;
  int evals = 0;  // in units of full-rod integrations

  static int residual_cb(N_Vector uu, N_Vector ff, void* data) {
    auto* self = static_cast<Impl*>(data);
    return self->residual(N_VGetArrayPointer(uu), N_VGetArrayPointer(ff)) ? 0 : 1;
  }
  static int jac_cb(N_Vector uu, N_Vector fu, SUNMatrix Jm, void* data, N_Vector, N_Vector) {
    return static_cast<Impl*>(data)->jacobian(N_VGetArrayPointer(uu), N_VGetArrayPointer(fu), Jm) ? 0 : 1;
  }

  // Start state of segment i from the scaled unknowns U.
  void start_state(const double* U, int i, State& y) const {
    if (i == 0) {
      ode->base_state(U, y);
      return;
    }
    const double* z = U + 6 + kZ * (i - 1);
    const double* s = sc.data() + 6 + kZ * (i - 1);
    Eigen::Map<Vec3>(y.data()) = Vec3(s[0] * z[0], s[1] * z[1], s[2] * z[2]);
    Eigen::Map<Mat3>(y.data() + 3) = Rbar[i] * expso3(Vec3(z[3], z[4], z[5]));
    for (int c = 0; c < 12; ++c) y[12 + c] = s[6 + c] * z[6 + c];
  }

  // Scaled continuity residual between the end of segment i and the start of segment i + 1.
  void continuity(const State& ye, const double* U, int i, double* r) const {
    State ys;
    start_state(U, i + 1, ys);
    const double* s = sc.data() + 6 + kZ * i;
    for (int c = 0; c < 3; ++c) r[c] = (ye[c] - ys[c]) / s[c];
    const Eigen::Map<const Mat3> Re(ye.data() + 3), Rs(ys.data() + 3);
    const Vec3 e = vee_skew(Rs.transpose() * Re);
    for (int c = 0; c < 3; ++c) r[3 + c] = e[c];
    for (int c = 0; c < 12; ++c) r[6 + c] = (ye[12 + c] - ys[12 + c]) / s[6 + c];
  }

  bool segment(const double* U, int i, double* r, State& ye) {
    start_state(U, i, ye);
    bool ok = ode->integrate(jb[i], jb[i + 1], ye);
    if (i < M - 1) continuity(ye, U, i, r);
    else ok = ode->tip_residual(ye, r) && ok;
    return ok;
  }

  double* block(double* F, int i) const { return F + kZ * i; }  // residual block of segment i

  bool residual(const double* U, double* F) {
    bool ok = true;
    for (int i = 0; i < M; ++i) ok = segment(U, i, block(F, i), y_end[i]) && ok;
    evals++;
    for (int i = 0; i < n; ++i)
      if (!std::isfinite(F[i])) return false;
    return ok;
  }

  // Difference-quotient Jacobian using the bidiagonal block structure: a column of unknown
  // block b changes only residual block b (through segment b's integration) and block b - 1
  // (through the continuity target, no integration).
  bool jacobian(const double* U0, const double* F0, SUNMatrix Jm) {
    SUNMatZero(Jm);
    std::vector<double>& Up = scratch_u;
    std::copy(U0, U0 + n, Up.begin());
    double r[kZ];
    State ye;
    for (int col = 0; col < n; ++col) {
      const int b = col < 6 ? 0 : 1 + (col - 6) / kZ;
      const double h = 1.5e-8 * std::max(1.0, std::fabs(U0[col]));
      Up[col] = U0[col] + h;
      double* jc = SUNDenseMatrix_Column(Jm, col);
      const int rows_b = b < M - 1 ? kZ : 6;
      if (!segment(Up.data(), b, r, ye)) return false;
      for (int k = 0; k < rows_b; ++k) jc[kZ * b + k] = (r[k] - F0[kZ * b + k]) / h;
      if (b >= 1) {
        continuity(y_end[b - 1], Up.data(), b - 1, r);
        for (int k = 0; k < kZ; ++k) jc[kZ * (b - 1) + k] = (r[k] - F0[kZ * (b - 1) + k]) / h;
      }
      Up[col] = U0[col];
    }
    evals += (n + M - 1) / M;  // about n segment integrations
    return true;
  }
  std::vector<double> scratch_u, scratch_u0, scratch_f;  // preallocated: no allocation per step

  explicit Impl(const MultipleShootingOptions& o) : opt(o) { SUNContext_Create(nullptr, &ctx); }

  ~Impl() {
    kin.reset();
    SUNContext_Free(&ctx);
  }

  void prepare(int n_intervals) {  // sizes depend on N: allocate on first use only
    if (n_intervals == N && kin) return;
    N = n_intervals;
    M = opt.segments > 0 ? opt.segments : std::clamp(N / 5, 2, 8);
    M = std::clamp(M, 1, N);
    jb.resize(M + 1);
    for (int i = 0; i <= M; ++i) jb[i] = (i * N) / M;
    n = 6 + kZ * (M - 1);
    Rbar.assign(M, Mat3::Identity());
    y_end.assign(M, State::Zero());
    sc.resize(n);
    scratch_u.assign(n, 0.0);
    scratch_u0.assign(n, 0.0);
    scratch_f.assign(n, 0.0);
    kin = std::make_unique<KinsolNewton>(ctx, n, residual_cb, jac_cb, this, opt.tol, opt.max_iterations);
  }
};

MultipleShootingSolver::MultipleShootingSolver(const MultipleShootingOptions& opt)
    : impl_(new Impl(opt)) {}
MultipleShootingSolver::~MultipleShootingSolver() = default;

SolveReport MultipleShootingSolver::solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool) {
  Impl& s = *impl_;
  s.ode = &ode;
  s.prepare(ode.model().N());
  s.evals = 0;
  const Workspace& ws = ode.workspace();
  const double L = ode.model().spec().length;
  const double qc = L * std::max(ws.c0, 1.0), wc = std::max(ws.c0, 1.0);
  // Scales and the initial guess: the base unknowns as given, the interior shooting nodes
  // from the last committed state (rotations relative to it).
  double* U = s.kin->data();
  for (int i = 0; i < 6; ++i) {
    s.sc[i] = 1.0;
    U[i] = x[i];
  }
  for (int i = 1; i < s.M; ++i) {
    const int j = s.jb[i];
    double* sc = s.sc.data() + 6 + kZ * (i - 1);
    double* z = U + 6 + kZ * (i - 1);
    const double scales[6] = {L, 1.0, ode.force_scale(), ode.moment_scale(), qc, wc};
    for (int g = 0; g < 6; ++g)
      for (int c = 0; c < 3; ++c) sc[3 * g + c] = scales[g];
    s.Rbar[i] = ws.cur.R[j];
    const Vec3* v[6] = {&ws.cur.p[j], nullptr, &ws.cur.n[j], &ws.cur.m[j], &ws.cur.q[j], &ws.cur.w[j]};
    for (int g = 0; g < 6; ++g)
      for (int c = 0; c < 3; ++c) z[3 * g + c] = v[g] ? (*v[g])[c] / sc[3 * g + c] : 0.0;
  }
  int flag = 0;
  long iters = 0, total = 0;
  bool ok = false;
  std::vector<double>& U0 = s.scratch_u0;
  std::copy(U, U + s.n, U0.begin());
  for (int attempt = 0; attempt < 2 && !ok; ++attempt) {
    std::copy(U0.begin(), U0.end(), U);
    flag = s.kin->solve(attempt == 1, &iters);
    total += iters;
    ok = KinsolNewton::ok(flag);
  }
  for (int i = 0; i < 6; ++i) x[i] = U[i];
  // Record the node states of the returned point with one sweep over all segments.
  std::vector<double>& F = s.scratch_f;
  const bool finite = s.residual(U, F.data());
  double rmax = 0;
  for (double f : F) rmax = std::max(rmax, std::isfinite(f) ? std::fabs(f) : INFINITY);
  SolveReport rep;
  rep.flag = flag;
  rep.iterations = static_cast<int>(total);
  rep.residual_evals = s.evals;
  rep.residual = rmax;
  rep.converged = ok && finite && rmax <= 10 * s.opt.tol;
  return rep;
}

}  // namespace softarm
