#include "softarm/collocation.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/QR>

#include "abd_lu.hpp"
#include "line_search.hpp"
#include "so3.hpp"

namespace softarm {

namespace {

constexpr int kZ = 18;  // unknowns per node j >= 1: p, rotation increment, n, m, q, w
constexpr double kMaxTurn = 0.3;  // [rad] per Newton step and node
constexpr double kMaxMove = 0.1;  // [L] per Newton step and node
// The refresh decision of newton() (refresh_pays): the contraction of |F| per iteration after a
// refresh (1e-3 to 4e-3 measured mid-step on the soft arm of bench_rod.py), and the weight of a
// refresh's cost. The kept factorization's estimate is optimistic (its rate worsens as the
// iterate moves away from where it was formed); of the weights 1, 0.7, 0.5 and 0.35, 0.5 gave
// the shortest median steps at N 40, 100 and 200 (bench_rod.py, undamped and damped).
constexpr double kFreshRate = 3e-3;
constexpr double kRefreshCostWeight = 0.5;

// RK4 steps integrate_lanes takes over n intervals with the given stride (its loop).
int coarse_steps(int n, int stride) {
  if (stride == 1) return n;
  const int whole = n / stride, rest = n % stride;
  return whole + (rest >= 2 ? 1 : rest);
}

// u from R_s = R u^ (3.2): u = vee(R^T R_s).
Vec3 curvature(const State& y, const State& dy) {
  const Eigen::Map<const Mat3> R(y.data() + 3), Rs(dy.data() + 3);
  const Mat3 U = R.transpose() * Rs;
  return 0.5 * Vec3(U(2, 1) - U(1, 2), U(0, 2) - U(2, 0), U(1, 0) - U(0, 1));
}

void store_node_state(const NodeStates& s, int j, State& o) {
  o.segment<3>(0) = s.p[j];
  Eigen::Map<Mat3>(o.data() + 3) = s.R[j];
  o.segment<3>(12) = s.n[j];
  o.segment<3>(15) = s.m[j];
  o.segment<3>(18) = s.q[j];
  o.segment<3>(21) = s.w[j];
}

// The Newton system: block i (0 .. M-2) holds the kZ residual rows of continuity (RK4
// segments) or of the trapezoidal rule (interval i), on the unknowns of node i (A; the 6 base
// unknowns for i = 0) and of node i + 1 (B); T the 6 free-end rows on the last node's unknowns.
// Without node terms the position enters no right-hand side: only the position rows depend on
// a position, and they depend on the positions only through + or - identity
// (+ for node i, - for node i + 1 in continuity; the reverse in the trapezoidal rule). The
// block LU then works on the 15 other unknowns per node (about 0.6x its work with 18), and the
// position steps follow from their rows by a recurrence from the clamp (solve()).
class BlockSystem {
 public:
  // M - 1 blocks; reduced: positions eliminated; sign_a: the position rows' derivative with
  // respect to node i's own position (+1 continuity, -1 trapezoidal rule).
  void resize(int M, bool reduced, double sign_a) {
    if (M == M_ && reduced == reduced_ && sign_a == sign_a_) return;
    M_ = M, reduced_ = reduced, sign_a_ = sign_a;
    const int b = reduced ? kZ - 3 : kZ;
    lu_.resize(M - 1, 6, b);
    pa_.assign(static_cast<size_t>(M - 1) * 3 * kZ, 0.0);
    pb_.assign(static_cast<size_t>(M - 1) * 3 * kZ, 0.0);
    rz_.assign(6 + static_cast<size_t>(b) * (M - 1), 0.0);
    rp_.assign(static_cast<size_t>(M - 1) * 3, 0.0);
  }
  bool reduced() const { return reduced_; }
  // Entries by full row k (0 .. kZ-1) and column c (node unknowns 0 .. kZ-1; base 0 .. 5). In
  // reduced form the position columns are known and are not set.
  void A(int i, int k, int c, double v) { *a_at(i, k, c) = v; }
  void B(int i, int k, int c, double v) { *b_at(i, k, c) = v; }
  void T(int k, int c, double v) { lu_.T(k, reduced_ ? c - 3 : c) = v; }
  // Row k of A(i) at the m <= kMaxLanes columns c0 .. c0 + m - 1: one run of the row-major
  // storage (the difference columns of a lane pass, written by rows).
  void A_row(int i, int k, int c0, const double* v, int m) {
    double* d = a_at(i, k, c0);
    for (int q = 0; q < m; ++q) d[q] = v[q];
  }
  // Columns c0 .. c1 - 1 of B(i) set to minus the identity's (the continuity columns of the
  // additive components), row by row.
  void B_minus_identity(int i, int c0, int c1) {
    for (int k = 0; k < kZ; ++k) {
      double* d = b_at(i, k, c0);
      for (int c = c0; c < c1; ++c) d[c - c0] = k == c ? -1.0 : 0.0;
    }
  }
  bool factor() { return lu_.factor(); }

  // x: the right-hand side, rows as the residual (kZ per block, 6 at the free end), in place to
  // the step, unknowns as the iterate (6 base, kZ per node).
  void solve(double* x) {
    if (!reduced_) return lu_.solve(x);
    constexpr int b = kZ - 3;
    const int nb = M_ - 1;
    for (int i = 0; i < nb; ++i) {
      for (int k = 0; k < 3; ++k) rp_[3 * i + k] = x[kZ * i + k];
      for (int k = 3; k < kZ; ++k) rz_[b * i + k - 3] = x[kZ * i + k];
    }
    for (int k = 0; k < 6; ++k) rz_[b * nb + k] = x[kZ * nb + k];
    lu_.solve(rz_.data());
    for (int k = 0; k < 6; ++k) x[k] = rz_[k];
    for (int i = 1; i <= nb; ++i)
      for (int c = 3; c < kZ; ++c) x[6 + kZ * (i - 1) + c] = rz_[6 + b * (i - 1) + c - 3];
    // Position rows of block i: sign_a dp_i - sign_a dp_i+1 + pa_i z_i + pb_i z_i+1 = rhs.
    for (int i = 0; i < nb; ++i) {
      const double* zi = i == 0 ? x : x + 6 + kZ * (i - 1);
      double* zn = x + 6 + kZ * i;
      const int nci = i == 0 ? 6 : kZ;
      for (int k = 0; k < 3; ++k) {
        const double* a = &pa_[(static_cast<size_t>(i) * 3 + k) * kZ];
        const double* bb = &pb_[(static_cast<size_t>(i) * 3 + k) * kZ];
        const int c0 = i == 0 ? 0 : 3;
        const double v = rp_[3 * i + k] - abd_detail::dot(a + c0, zi + c0, nci - c0) -
                         abd_detail::dot(bb + 3, zn + 3, kZ - 3);
        const double own = i == 0 ? 0.0 : sign_a_ * zi[k];
        zn[k] = (own - v) * sign_a_;  // sign_a is +-1
      }
    }
  }

 private:
  // Where entry (k, c) of A(i) or B(i) is stored: the LU's block, or (reduced, k < 3) the
  // position rows; a row's columns are contiguous in either.
  double* a_at(int i, int k, int c) {
    if (!reduced_) return &lu_.A(i, k, c);
    if (k < 3) return &pa_[(static_cast<size_t>(i) * 3 + k) * kZ + c];
    return &lu_.A(i, k - 3, i == 0 ? c : c - 3);
  }
  double* b_at(int i, int k, int c) {
    if (!reduced_) return &lu_.B(i, k, c);
    if (k < 3) return &pb_[(static_cast<size_t>(i) * 3 + k) * kZ + c];
    return &lu_.B(i, k - 3, c - 3);
  }
  int M_ = 0;
  bool reduced_ = false;
  double sign_a_ = 0;
  AbdLu lu_;
  std::vector<double> pa_, pb_, rz_, rp_;
};

}  // namespace

struct CollocationSolver::Impl {
  CollocationOptions opt;
  ArcLength* ode = nullptr;
  int N = 0, M = 0, n = 0;
  double L = 0;
  std::vector<int> jb;  // segment boundaries (node indices), M + 1 entries
  double sc[kZ];        // physical = sc * scaled, per component of a node's unknowns and residuals
  double isc[kZ];       // 1 / sc (the residuals multiply: no division per entry)

  // Start states of the segments (Y[0] is the base) and their end states: iterate and trial.
  std::vector<State> Y, Yt, Ye, Yet;
  Eigen::Matrix<double, 6, 1> x, xt;  // scaled base unknowns
  Eigen::VectorXd Rv, Rt, dz;         // residuals (18 per continuity, 6 at the tip), step
  BlockSystem lu;
  bool jac_valid = false;
  double jac_c0 = NAN;
  long jac_sections = -1;
  const ArcLength* jac_ode = nullptr;
  long factorizations = 0;
  long intervals = 0;       // RK4 intervals integrated in this solve
  long lane_intervals = 0;  // RK4 intervals integrated in lane passes (difference columns)
  // The refresh decision's costs, in RK4 steps of kMaxLanes lanes: a residual sweep's (packed
  // RK4 segments) and the last refresh's difference columns.
  long sweep_lane_steps = 0, refresh_lane_steps = 0;
  // RK4 residual sweeps with the segments side by side (no node terms), and whether the last
  // sweep's recordings still wait in ArcLength's packs.
  bool packed = false, record_pending = false;

  // Committed states at the segment starts of the last kHist steps (a ring, newest at head-1)
  // for the prediction, and the candidates formed for the step being solved.
  static constexpr int kOrder = WarmStart::kOrder, kWindow = WarmStart::kWindow;
  static constexpr int kHist = kOrder + kWindow + 1, kCand = 2;
  std::vector<State> hist[kHist], cand[kCand];
  Eigen::Matrix<double, 6, 1> hx[kHist];  // scaled base unknowns of the same steps
  int head = 0, count = 0, best = 0;
  bool have[kCand] = {false, false};
  long hist_step = -2, cand_step = -3, solved_step = -3;
  double hist_c0 = NAN, solved_c0 = NAN;
  const ArcLength* hist_ode = nullptr;
  int back(int i) const { return (head - 1 - i + 2 * kHist) % kHist; }  // i = 0: newest

  int requested = 0;  // set_segments
  // The arc-length scheme (set_scheme): trap, stag the trapezoidal rule or the staggered
  // scheme, both with every node's unknowns (nodal).
  ArcLengthScheme scheme = ArcLengthScheme::RK4, scheme_wanted = ArcLengthScheme::RK4;
  bool trap = false, stag = false, nodal = false;
  // Staggered scheme: the midpoints and the nodes' cell sources (F, G) at the point of the last
  // evaluation.
  std::vector<ArcLength::MidPoint> mid;
  std::vector<Vec3> cf, cg;
  explicit Impl(const CollocationOptions& o) : opt(o), scheme_wanted(o.scheme) {
    if (o.jacobian_stride < 1 || o.jacobian_stride > 3)
      throw InvalidArgument("CollocationOptions::jacobian_stride must be 1, 2 or 3");
  }

  // Sizes for N intervals in `segments` segments: allocates only when they change.
  // With the trapezoidal scheme every node is a "segment start" (M = N + 1 of them; the last
  // one, node N, carries the tip conditions).
  void prepare(ArcLength& o, int segments) {
    ode = &o;
    const int NN = o.model().N();
    const int MM = scheme_wanted != ArcLengthScheme::RK4 ? NN + 1 : std::clamp(segments, 2, NN);
    if (NN == N && MM == M && scheme == scheme_wanted && !Y.empty()) return;
    scheme = scheme_wanted;
    trap = scheme == ArcLengthScheme::Trapezoidal;
    stag = scheme == ArcLengthScheme::Staggered;
    nodal = trap || stag;
    mid.resize(NN);
    cf.resize(NN + 1);
    cg.resize(NN + 1);
    N = NN;
    M = MM;
    n = 6 + kZ * (M - 1);
    L = o.model().spec().length;
    jb.resize(M + 1);
    for (int i = 0; i <= M; ++i) jb[i] = nodal ? std::min(i, N) : (i * N) / M;
    for (auto* v : {&Y, &Yt}) v->assign(M, State::Zero());
    // End states; with the trapezoidal rule the node rates, and after them the rates of the
    // nodes as their interval's end (node terms may differ between a node's two sides).
    for (auto* v : {&Ye, &Yet}) v->assign(trap ? 2 * M : M, State::Zero());
    for (auto& v : hist) v.assign(M, State::Zero());
    for (auto& v : cand) v.assign(M, State::Zero());
    head = 0;
    Rv.setZero(n);
    Rt.setZero(n);
    dz.setZero(n);
    // A residual sweep integrates the segments in groups of kMaxLanes, each as long as its
    // longest segment.
    constexpr int K = ArcLength::kMaxLanes;
    sweep_lane_steps = 0;
    for (int g = 0; g * K < M; ++g) {
      int longest = 0;
      for (int i = g * K; i < std::min(M, g * K + K); ++i) longest = std::max(longest, jb[i + 1] - jb[i]);
      sweep_lane_steps += longest;
    }
    jac_valid = false;
    count = 0;
    hist_step = -2;
  }

  void set_scales(const Workspace& ws) {
    // Positions by L, rotations in radians, n, m as the base unknowns (3.6). A velocity error
    // dq at a segment start acts through rho A q_t = rho A (c0 q + q_h) of (3.1), (3.3) on the
    // segment: q is scaled so that this force over a segment equals the force scale, w
    // likewise per length L (as multiple_shooting.cpp).
    const double fc = ode->force_scale(), mc = ode->moment_scale();
    const double ell = L / M;
    const double qc = ws.c0 > 0 ? fc / (ws.cache[0].rho_a * ws.c0 * ell) : L;
    const double g[6] = {L, 1.0, fc, mc, qc, qc / L};
    for (int i = 0; i < 6; ++i)
      for (int k = 0; k < 3; ++k) sc[3 * i + k] = g[i], isc[3 * i + k] = 1.0 / g[i];
  }

  // y (+) scaled step d: p, n, m, q, w additive, R right-multiplied by cay(theta) (agrees
  // with exp(theta) to first order, as a retraction must, without trigonometric functions).
  void retract(const State& y, const double* d, State& out) const {
    out = y;
    for (int k = 0; k < 3; ++k) out[k] += sc[k] * d[k];
    const Eigen::Map<const Mat3> R(y.data() + 3);
    Eigen::Map<Mat3>(out.data() + 3).noalias() = R * so3::cay(Vec3(d[3], d[4], d[5]));
    for (int k = 0; k < 12; ++k) out[12 + k] += sc[6 + k] * d[6 + k];
  }

  // Scaled continuity residual between a segment's end state ye and the next start ys.
  void continuity(const State& ye, const State& ys, double* r) const {
    for (int c = 0; c < 3; ++c) r[c] = (ye[c] - ys[c]) * isc[c];
    const Eigen::Map<const Mat3> Re(ye.data() + 3), Rs(ys.data() + 3);
    const Vec3 e = so3::vee_skew(Rs.transpose() * Re);
    for (int c = 0; c < 3; ++c) r[3 + c] = e[c];
    for (int c = 0; c < 12; ++c) r[6 + c] = (ye[12 + c] - ys[12 + c]) * isc[6 + c];
  }

  // Scaled trapezoidal-rule residual of interval j between nodes a = j and b = j + 1:
  // y_b - y_a = ds/2 (f(y_a) + f(y_b)) and R_b = R_a cay(ds/2 (u_a + u_b)).
  void interval(const State& ya, const State& yb, const State& fa, const State& fb, double* r) const {
    const double hh = 0.5 * ode->model().ds();
    for (int k = 0; k < 3; ++k) r[k] = (yb[k] - ya[k] - hh * (fa[k] + fb[k])) * isc[k];
    const Eigen::Map<const Mat3> Ra(ya.data() + 3), Rb(yb.data() + 3);
    const Vec3 e = so3::cayley_log(Ra.transpose() * Rb) - hh * (curvature(ya, fa) + curvature(yb, fb));
    for (int k = 0; k < 3; ++k) r[3 + k] = e[k];
    for (int k = 0; k < 12; ++k) r[6 + k] = (yb[12 + k] - ya[12 + k] - hh * (fa[12 + k] + fb[12 + k])) * isc[6 + k];
  }

  // Scaled residual of the staggered scheme on interval i: the kinematics from node i to i + 1
  // through midpoint a (i + 1/2), and the momentum balance of node i + 1's cell between a and
  // b (i + 3/2; b = null for the tip's half cell, whose outer face is the free end with node
  // N's n, m): the forces' moment about the node takes their lever ds/2 p_s at each face.
  void stag_interval(const State& yi, const State& yn, const ArcLength::MidPoint& a,
                     const ArcLength::MidPoint* b, const Vec3& F, const Vec3& G, double* r) const {
    const double ds = ode->model().ds(), hc = b ? ds : 0.5 * ds;
    const Vec3 dp = yn.segment<3>(0) - yi.segment<3>(0) - ds * a.ps;
    const Eigen::Map<const Mat3> Rn(yn.data() + 3);
    const Vec3 e = so3::cayley_log((a.R * a.half).transpose() * Rn);
    const Vec3 nb = b ? b->n : Vec3(yn.segment<3>(12)), mb = b ? b->m : Vec3(yn.segment<3>(15));
    Vec3 lever = a.ps.cross(a.n);
    if (b) lever += b->ps.cross(b->n);
    const Vec3 rn = nb - a.n - hc * F;
    const Vec3 rm = mb - a.m + 0.5 * ds * lever - hc * G;
    const Vec3 qm = 0.5 * (yi.segment<3>(18) + yn.segment<3>(18)), wm = 0.5 * (yi.segment<3>(21) + yn.segment<3>(21));
    const Vec3 rq = yn.segment<3>(18) - yi.segment<3>(18) - ds * (a.vt - a.u.cross(qm) + wm.cross(a.v));
    const Vec3 rw = yn.segment<3>(21) - yi.segment<3>(21) - ds * (a.ut - a.u.cross(wm));
    for (int k = 0; k < 3; ++k) {
      r[k] = dp[k] * isc[k];
      r[3 + k] = e[k];
      r[6 + k] = rn[k] * isc[6 + k];
      r[9 + k] = rm[k] * isc[9 + k];
      r[12 + k] = rq[k] * isc[12 + k];
      r[15 + k] = rw[k] * isc[15 + k];
    }
  }

  // The base reaction n(0), m(0) of the staggered scheme from the half cell [0, ds/2].
  void stag_base(Vec3& n0, Vec3& m0) const {
    const double hh = 0.5 * ode->model().ds();
    const ArcLength::MidPoint& a = mid[0];
    n0 = a.n - hh * cf[0];
    m0 = a.m + hh * a.ps.cross(a.n) - hh * cg[0];
  }

  // The staggered scheme's residuals at (xs, Ys); mid, cf, cg keep that point's midpoints and
  // cells for stag_record.
  bool stag_residual(const Eigen::Matrix<double, 6, 1>& xs, std::vector<State>& Ys, Eigen::VectorXd& r) {
    ode->base_state(xs.data(), Ys[0]);  // n, m: the first midpoint's, in its material frame
    for (int i = 0; i < N; ++i) ode->staggered_mid(i, Ys[i], mid[i]);
    for (int j = 0; j <= N; ++j) ode->staggered_node(j, Ys[j], cf[j], cg[j]);
    for (int i = 0; i < N; ++i)
      stag_interval(Ys[i], Ys[i + 1], mid[i], i + 1 < N ? &mid[i + 1] : nullptr, cf[i + 1], cg[i + 1], r.data() + kZ * i);
    intervals += N / 4 + 1;  // about as many evaluations as the trapezoidal rule's
    const bool ok = ode->tip_residual(Ys[N], r.data() + kZ * N);
    return ok && r.allFinite();
  }

  // The node outputs and slots of the iterate (Y; mid, cf, cg as its last residual left them),
  // recorded once per solve rather than at every trial point. A node's wrench is the mean of
  // its two faces' (the base's and the tip's from their half cells).
  void stag_record() {
    Vec3 n0, m0;
    stag_base(n0, m0);
    ode->record_staggered_node(0, Y[0], n0, m0);
    for (int j = 1; j < N; ++j)
      ode->record_staggered_node(j, Y[j], 0.5 * (mid[j - 1].n + mid[j].n), 0.5 * (mid[j - 1].m + mid[j].m));
    ode->record_staggered_node(N, Y[N], Y[N].segment<3>(12), Y[N].segment<3>(15));
    for (int i = 0; i < N; ++i)
      ode->record_staggered_mid(i, mid[i], 0.5 * (Y[i].segment<3>(18) + Y[i + 1].segment<3>(18)),
                                0.5 * (Y[i].segment<3>(21) + Y[i + 1].segment<3>(21)));
  }

  // A node's unknowns in the staggered scheme from committed node states s and the committed
  // midpoint slots: the midpoint wrench (material frame) from (3.8) in Kelvin-Voigt form,
  // R^T n = K (v - v*) + B v_t + the actuators' share; the tip keeps its global n, m.
  void store_staggered_state(const Workspace& ws, int j, State& o) const {
    store_node_state(ws.cur, j, o);
    if (j >= N) return;
    const int slot = 4 * j + 1;
    const SectionProps& sec = ws.sec[2 * j + 1];
    const SlotValues &x = ws.slot_cur[slot], &xt = ws.slot_rate[slot];
    Vec3 nl = sec.k_se.cwiseProduct(x.ev) + sec.b_se.cwiseProduct(xt.ev);
    Vec3 ml = sec.k_bt.cwiseProduct(x.eu) + sec.b_bt.cwiseProduct(xt.eu);
    if (ws.actuators.active) {
      nl += ws.load_scale * ws.actuators.n_local[slot];
      ml += ws.load_scale * ws.actuators.m_local[slot];
    }
    o.segment<3>(12) = nl;
    o.segment<3>(15) = ml;
  }
  void store_state(const Workspace& ws, int j, State& o) const {
    if (stag)
      store_staggered_state(ws, j, o);
    else
      store_node_state(ws.cur, j, o);
  }

  // RK4 over segment i from start state y0 (3.1), (3.2); records nodes jb[i] .. jb[i+1]-1.
  bool integrate(int i, const State& y0, State& ye) {
    ye = y0;
    intervals += jb[i + 1] - jb[i];
    return ode->integrate(jb[i], jb[i + 1], ye);
  }

  // All residuals at (xs, Ys); end states into Yes. Records every node's outputs and every
  // RK4 slot in ws.trial, as a single-shooting integration does.
  bool residual(const Eigen::Matrix<double, 6, 1>& xs, std::vector<State>& Ys, std::vector<State>& Yes,
                Eigen::VectorXd& r) {
    if (stag) return stag_residual(xs, Ys, r);
    ode->base_state(xs.data(), Ys[0]);
    bool ok = true;
    if (trap) {  // Ye holds the rates f(y) at the nodes (as their interval's start, then end)
      const bool sided = !ode->terms.empty();
      for (int j = 0; j < N; ++j) ode->node_rate(j, Ys[j], Yes[j], true, sided ? j : -1);
      ode->node_rate(N, Ys[N], Yes[N], true, sided ? N - 1 : -1);
      if (sided)
        for (int j = 1; j < N; ++j) ode->node_rate(j, Ys[j], Yes[M + j], false, j - 1);
      for (int j = 0; j < N; ++j) interval(Ys[j], Ys[j + 1], Yes[j], end_rate(Yes, j + 1), r.data() + kZ * j);
      intervals += N / 4 + 1;  // N + 1 stage evaluations: about a quarter of an RK4 sweep
      ok = ode->tip_residual(Ys[N], r.data() + kZ * N);
      return ok && r.allFinite();
    }
    if (packed) {
      // Segments side by side in SIMD lanes, kMaxLanes at a time (their starts are unknowns,
      // so they are independent), recordings kept packed until the solve returns.
      constexpr int K = ArcLength::kMaxLanes;
      for (int g = 0; g * K < M; ++g) {
        for (int l = 0; l < K && g * K + l < M; ++l) Yes[g * K + l] = Ys[g * K + l];
        ok = ode->integrate_segment_group(g, &Yes[g * K]) && ok;
      }
      intervals += N;
      record_pending = true;
    } else {
      for (int i = 0; i < M; ++i) ok = integrate(i, Ys[i], Yes[i]) && ok;
    }
    for (int i = 0; i < M - 1; ++i) continuity(Yes[i], Ys[i + 1], r.data() + kZ * i);
    ok = ode->tip_residual(Yes[M - 1], r.data() + kZ * (M - 1)) && ok;
    return ok && r.allFinite();
  }

  // The trapezoidal rule's rate of node j as the end of interval j - 1 (rates: Ye or Yet).
  const State& end_rate(const std::vector<State>& rates, int j) const {
    return !ode->terms.empty() && j < N ? rates[M + j] : rates[j];
  }

  // The scaled residual that segment i's end state ye enters: continuity with the next start,
  // or (last segment) the tip conditions; kZ or 6 values.
  void end_residual(int i, const State& ye, double* r) {
    if (i < M - 1)
      continuity(ye, Y[i + 1], r);
    else
      ode->tip_residual(ye, r);
  }

  // Step of difference column c of segment start i (scaled), and the perturbed start state.
  double perturbed_start(int i, int c, State& yp) {
    if (i == 0) {
      const double eps = 1.5e-8 * std::max(1.0, std::fabs(x[c]));
      xt = x;
      xt[c] += eps;
      ode->base_state(xt.data(), yp);
      return eps;
    }
    if (c >= 3 && c < 6) {  // a rotation increment: R exp(theta)
      double d[kZ] = {0};
      d[c] = 1.5e-8;
      retract(Y[i], d, yp);
      return d[c];
    }
    const int at = c < 3 ? c : c + 6;  // additive components: retract() without the rotation
    const double e = 1.5e-8 * std::max(1.0, std::fabs(Y[i][at] / sc[c]));
    yp = Y[i];
    yp[at] += sc[c] * e;
    return e;
  }

  // Difference Jacobian, block by block: a perturbation of segment start i changes the end of
  // segment i and the continuity target of segment i - 1 (no integration). RK4 segments: the
  // columns of a segment are integrated kMaxLanes at a time in SIMD lanes (arclength_lanes.cpp)
  // and differenced against the iterate's own end state (Ye, Rv) from the residual sweep: the
  // two integrations agree to rounding, which the 1.5e-8 steps turn into relative errors of
  // about 1e-7 in the columns (with jacobian_stride 2 the base is integrated in a lane too). An
  // additive column's continuity block is known (-1 in its own row). Without node terms the
  // position columns are known and not computed (BlockSystem). Every entry of the blocks is
  // written here, so the factorization's storage needs no clearing.
  bool jacobian() {
    jac_valid = false;
    const long lane0 = lane_intervals;
    lu.resize(M, ode->terms.empty(), nodal ? -1.0 : 1.0);
    if (stag) return stag_jacobian();
    double r[kZ];
    constexpr int K = ArcLength::kMaxLanes;
    State ys[K];
    double eps[K];
    for (int i = 0; i < M; ++i) {
      const int nc = i == 0 ? 6 : kZ;
      const int first = i > 0 && lu.reduced() ? 3 : 0;
      if (!trap) {
        const int nr = i < M - 1 ? kZ : 6;
        // stride 1: columns against the iterate's own end residual. stride 2 or 3: coarse RK4
        // steps, so the base is integrated the same way, in the first pass's first lane.
        const int stride = opt.jacobian_stride;
        double rbase[kZ];
        const double* rb = Rv.data() + kZ * i;  // end residual of segment i at the iterate
        const bool coarse = stride > 1;
        int c0 = first;
        bool base_lane = coarse;
        if (i > 0) {  // an additive component moves the continuity by -1 in its own row
          if (first < 3) lu.B_minus_identity(i - 1, first, 3);
          lu.B_minus_identity(i - 1, 6, kZ);
        }
        while (c0 < nc) {
          const int off = base_lane ? 1 : 0;
          const int m = std::min(K - off, nc - c0);
          if (base_lane) ys[0] = Y[i];
          if (base_lane && i == 0) ode->base_state(x.data(), ys[0]);
          for (int q = 0; q < m; ++q) {
            const int c = c0 + q;
            eps[q] = perturbed_start(i, c, ys[off + q]);
            if (i == 0) continue;
            if (c < 3 || c >= 6) continue;  // additive: B_minus_identity above
            continuity(Ye[i - 1], ys[off + q], r);
            for (int k = 0; k < kZ; ++k) lu.B(i - 1, k, c, (r[k] - Rv[kZ * (i - 1) + k]) * (1.0 / eps[q]));
          }
          ode->integrate_lanes(jb[i], jb[i + 1], ys, m + off, stride);
          lane_intervals += coarse_steps(jb[i + 1] - jb[i], stride);
          if (base_lane) {
            end_residual(i, ys[0], rbase);
            rb = rbase;
          }
          double cols[kZ][K];  // this pass's columns, by rows
          for (int q = 0; q < m; ++q) {
            end_residual(i, ys[off + q], r);
            const double inv = 1.0 / eps[q];
            for (int k = 0; k < nr; ++k) cols[k][q] = (r[k] - rb[k]) * inv;
          }
          for (int k = 0; k < nr; ++k) {
            if (i < M - 1) {
              lu.A_row(i, k, c0, cols[k], m);
            } else {
              for (int q = 0; q < m; ++q) lu.T(k, c0 + q, cols[k][q]);
            }
          }
          c0 += m;
          base_lane = false;
        }
        continue;
      }
      // Trapezoidal rule: a node's perturbation changes its rate only: intervals i - 1 and i.
      // The perturbed rates are evaluated kMaxLanes columns at a time in SIMD lanes.
      // With node terms a node's rate is taken for each interval beside it (end_rate).
      State dys[K], dye[K];
      const bool sided = !ode->terms.empty() && i >= 1 && i < N;
      for (int c0 = first; c0 < nc; c0 += K) {
        const int m = std::min(K, nc - c0);
        for (int q = 0; q < m; ++q) eps[q] = perturbed_start(i, c0 + q, ys[q]);
        ode->node_rate_lanes(i, ys, dys, m, ode->terms.empty() ? -1 : std::min(i, N - 1));
        if (sided) ode->node_rate_lanes(i, ys, dye, m, i - 1);
        const State* as_end = sided ? dye : dys;
        for (int q = 0; q < m; ++q) {
          const int c = c0 + q;
          const double e = eps[q];
          // An additive component of a node (R unchanged) enters intervals i - 1 and i
          // linearly: its own +-1 and -ds/2 times the change of the node's rate (the rotation
          // rows: of its curvature vee(R^T R_s), linear in R_s). Rotation columns and the base
          // take the whole residual.
          const bool additive = i >= 1 && (c < 3 || c >= 6);
          if (additive) {
            const double hh = 0.5 * ode->model().ds(), he = hh / e;
            // g: -(the residual's change) + its own +-1, for the rate as interval i - 1's end
            // (side 0) and as interval i's start (side 1).
            for (int side = 0; side < 2 && (side == 0 || i < N); ++side) {
              const State df = side == 0 ? State(as_end[q] - end_rate(Ye, i)) : State(dys[q] - Ye[i]);
              const Vec3 dk = curvature(Y[i], df);
              for (int k = 0; k < kZ; ++k) {
                const double g = he * (k >= 3 && k < 6 ? dk[k - 3] : df[k < 3 ? k : k + 6] * isc[k]);
                if (side == 0)
                  lu.B(i - 1, k, c, (k == c ? 1.0 : 0.0) - g);
                else
                  lu.A(i, k, c, (k == c ? -1.0 : 0.0) - g);
              }
            }
          } else if (i >= 1) {
            interval(Y[i - 1], ys[q], Ye[i - 1], as_end[q], r);
            for (int k = 0; k < kZ; ++k) lu.B(i - 1, k, c, (r[k] - Rv[kZ * (i - 1) + k]) * (1.0 / e));
          }
          if (i < N) {
            if (!additive) {
              interval(ys[q], Y[i + 1], dys[q], end_rate(Ye, i + 1), r);
              for (int k = 0; k < kZ; ++k) lu.A(i, k, c, (r[k] - Rv[kZ * i + k]) * (1.0 / e));
            }
          } else {
            ode->tip_residual(ys[q], r);
            for (int k = 0; k < 6; ++k) lu.T(k, c, (r[k] - Rv[kZ * N + k]) * (1.0 / e));
          }
        }
      }
    }
    factorizations++;
    refresh_lane_steps = lane_intervals - lane0;
    jac_valid = lu.factor();
    return jac_valid;
  }

  // The staggered scheme's difference Jacobian: a node's unknowns enter its midpoint (i + 1/2)
  // and its cell, so a column changes the residuals of intervals i - 1 and i (or the tip's).
  bool stag_jacobian() {
    // The midpoints and cells at the iterate (the last residual may have been a trial point's).
    for (int i = 0; i < N; ++i) ode->staggered_mid(i, Y[i], mid[i]);
    for (int j = 0; j <= N; ++j) ode->staggered_node(j, Y[j], cf[j], cg[j]);
    double r[kZ];
    State yp;
    ArcLength::MidPoint mp;
    Vec3 fp, gp;
    const double ds = ode->model().ds();
    for (int i = 0; i <= N; ++i) {
      const int nc = i == 0 ? 6 : kZ;
      const int first = i > 0 && lu.reduced() ? 3 : 0;
      const bool inner = i > 0 && i < N;
      if (inner) stag_qw_columns(i);
      for (int c = first; c < nc; ++c) {
        if (inner && c >= 12) break;  // q, w: stag_qw_columns
        const double inv = 1.0 / perturbed_start(i, c, yp);
        if (inner && c >= 6) {
          // n, m of midpoint i: interval i as below; interval i - 1 sees them only in its
          // cell balance, through that midpoint's n, m and lever ps x n.
          ode->staggered_mid(i, yp, mp);
          const ArcLength::MidPoint& m0 = mid[i];
          const Vec3 dn = mp.n - m0.n;
          const Vec3 dm = mp.m - m0.m + 0.5 * ds * (mp.ps.cross(mp.n) - m0.ps.cross(m0.n));
          for (int k = 0; k < kZ; ++k) {
            const double v = k >= 6 && k < 9 ? dn[k - 6] * isc[k] : k >= 9 && k < 12 ? dm[k - 9] * isc[k] : 0.0;
            lu.B(i - 1, k, c, v * inv);
          }
          stag_interval(yp, Y[i + 1], mp, i + 1 < N ? &mid[i + 1] : nullptr, cf[i + 1], cg[i + 1], r);
          for (int k = 0; k < kZ; ++k) lu.A(i, k, c, (r[k] - Rv[kZ * i + k]) * inv);
          continue;
        }
        // The midpoint depends on R, n, m only, the cell on R, q, w only.
        const bool moves_mid = i == 0 || c < 12, moves_cell = i > 0 && (c < 6 || c >= 12);
        if (i < N) {
          if (moves_mid)
            ode->staggered_mid(i, yp, mp);
          else
            mp = mid[i];
        }
        if (moves_cell) {
          ode->staggered_node(i, yp, fp, gp);
        } else {
          fp = cf[i];
          gp = cg[i];
        }
        if (i >= 1) {
          stag_interval(Y[i - 1], yp, mid[i - 1], i < N ? &mp : nullptr, fp, gp, r);
          for (int k = 0; k < kZ; ++k) lu.B(i - 1, k, c, (r[k] - Rv[kZ * (i - 1) + k]) * inv);
        }
        if (i < N) {
          stag_interval(yp, Y[i + 1], mp, i + 1 < N ? &mid[i + 1] : nullptr, cf[i + 1], cg[i + 1], r);
          for (int k = 0; k < kZ; ++k) lu.A(i, k, c, (r[k] - Rv[kZ * i + k]) * inv);
        } else {
          ode->tip_residual(yp, r);
          for (int k = 0; k < 6; ++k) lu.T(k, c, (r[k] - Rv[kZ * N + k]) * inv);
        }
      }
    }
    factorizations++;
    refresh_lane_steps = 0;
    jac_valid = lu.factor();
    return jac_valid;
  }

  // The q, w columns of inner node i (0 < i < N) of the staggered Jacobian, analytic: they
  // enter the kinematic rows rq, rw of intervals i - 1 and i linearly (the midpoint means qm,
  // wm), and interval i - 1's cell balance through cell i's F(q, w), G(w) (staggered_node_
  // jacobian); the midpoints do not depend on them.
  void stag_qw_columns(int i) {
    const double ds = ode->model().ds(), h = 0.5 * ds;
    Mat3 Fq, Fw, Gw;
    ode->staggered_node_jacobian(i, Y[i], Fq, Fw, Gw);
    const ArcLength::MidPoint &a = mid[i - 1], &b = mid[i];
    const Mat3 I = Mat3::Identity();
    // d(rq, rw)/d(q, w) of the node as interval i's start (b) and interval i - 1's end (a).
    const Mat3 Kb = -I + h * hat(b.u), Vb = h * hat(b.v), Ka = I + h * hat(a.u), Va = h * hat(a.v);
    for (int c = 12; c < kZ; ++c) {
      const int ax = (c - 12) % 3;
      const bool w = c >= 15;
      double ra[kZ] = {0}, rb[kZ] = {0};  // raw entries of B(i - 1) and A(i)
      for (int k = 0; k < 3; ++k) {
        ra[6 + k] = -ds * (w ? Fw(k, ax) : Fq(k, ax));
        ra[9 + k] = w ? -ds * Gw(k, ax) : 0.0;
        ra[12 + k] = w ? Va(k, ax) : Ka(k, ax);
        ra[15 + k] = w ? Ka(k, ax) : 0.0;
        rb[12 + k] = w ? Vb(k, ax) : Kb(k, ax);
        rb[15 + k] = w ? Kb(k, ax) : 0.0;
      }
      for (int k = 0; k < kZ; ++k) {
        lu.B(i - 1, k, c, ra[k] * isc[k] * sc[c]);
        lu.A(i, k, c, rb[k] * isc[k] * sc[c]);
      }
    }
  }

  // Trial point U + lam dz into (xt, Yt).
  void trial_point(double lam) {
    for (int k = 0; k < 6; ++k) xt[k] = x[k] + lam * dz[k];
    double d[kZ];
    for (int i = 1; i < M; ++i) {
      const double* s = dz.data() + 6 + kZ * (i - 1);
      for (int k = 0; k < kZ; ++k) d[k] = lam * s[k];
      retract(Y[i], d, Yt[i]);
    }
  }

  // Newton's method (as in multiple_shooting.cpp): a kept factorization must reduce |F|_2 by
  // 2x per step, else it is refreshed at the current iterate; it is also refreshed after a
  // step whose ratio |F_new|_2 / |F|_2 exceeds refresh_ratio, or where refresh_pays; a fresh
  // one takes Armijo backtracking steps. The last residual evaluated is the returned point's.
  int newton(bool fresh, bool full_newton, long& iters) {
    if (!residual(x, Y, Ye, Rv)) return -4;
    double f2 = Rv.squaredNorm();
    bool need_jac = fresh || !jac_valid;
    bool jac_fresh = false;
    while (Rv.lpNorm<Eigen::Infinity>() > opt.tol) {
      if (iters >= opt.max_iterations) return -3;
      if (need_jac) {
        if (!jacobian()) return -2;
        jac_fresh = true;
        need_jac = false;
      }
      dz = -Rv;
      lu.solve(dz.data());
      if (!dz.allFinite()) return -2;
      iters++;
      // Trust region on the geometry: no segment start turns by more than kMaxTurn or moves by
      // more than kMaxMove L in one Newton step.
      double big = 0;
      for (int i = 1; i < M; ++i) {
        const double* d = dz.data() + 6 + kZ * (i - 1);
        for (int k = 0; k < 3; ++k) big = std::max({big, std::fabs(d[k]) / kMaxMove, std::fabs(d[3 + k]) / kMaxTurn});
      }
      double lam = std::min(1.0, 1.0 / big), ft2 = INFINITY;
      const bool accepted = backtrack(jac_fresh, f2, lam, ft2, [&](double l) {
        trial_point(l);
        return residual(xt, Yt, Yet, Rt) ? Rt.squaredNorm() : INFINITY;
      });
      if (!accepted) {
        if (jac_fresh) {
          residual(x, Y, Ye, Rv);  // record the outputs of the returned point
          return -1;
        }
        need_jac = true;  // the kept factorization no longer serves: retake it here
        residual(x, Y, Ye, Rv);  // end states and recordings of the current iterate
        continue;
      }
      const double ratio = std::sqrt(ft2 / f2);
      x = xt;
      Y.swap(Yt);
      Ye.swap(Yet);
      Rv.swap(Rt);
      f2 = ft2;
      need_jac = full_newton || (!jac_fresh && (ratio > opt.refresh_ratio || refresh_pays(ratio)));
      jac_fresh = false;
    }
    return 0;
  }

  // Whether a refresh now is expected to cost less than going on with the kept factorization
  // (RK4 lane sweeps only). With the kept one, |F| falls by `ratio` per iteration: about
  // log(|F| / tol) / log(1 / ratio) more iterations; after a refresh by kFreshRate. A refresh
  // costs its RK4 lane steps over a sweep's, plus about one iteration for the factorization.
  bool refresh_pays(double ratio) const {
    if (!packed || !(ratio > 0) || sweep_lane_steps == 0 || refresh_lane_steps == 0) return false;
    const double lr = std::log(std::max(Rv.lpNorm<Eigen::Infinity>(), opt.tol) / opt.tol);
    const double saved = lr / std::log(1.0 / ratio) - lr / std::log(1.0 / kFreshRate);
    const double cost = static_cast<double>(refresh_lane_steps) / sweep_lane_steps + 1.0;
    return saved > kRefreshCostWeight * cost;
  }

  // ---- prediction ---------------------------------------------------------------------------

  double scaled_distance(const std::vector<State>& a, const std::vector<State>& b) const {
    double e = 0;
    for (int i = 1; i < M; ++i) {
      for (int k = 0; k < 3; ++k) e = std::max(e, std::fabs(a[i][k] - b[i][k]) / sc[k]);
      for (int k = 3; k < 12; ++k) e = std::max(e, std::fabs(a[i][k] - b[i][k]));
      for (int k = 12; k < 24; ++k) e = std::max(e, std::fabs(a[i][k] - b[i][k]) / sc[k - 6]);
    }
    return e;
  }

  void observe(ArcLength& o, int segments) {
    const Workspace& ws = o.workspace();
    if (ws.c0 == 0.0) return;
    prepare(o, segments);
    const long k = ws.steps_since_rest;
    if (k == hist_step && hist_c0 == ws.c0 && hist_ode == &o) return;
    const bool extends = k == hist_step + 1 && hist_c0 == ws.c0 && hist_ode == &o && k > 0;
    if (!extends) {
      count = 0;
      best = 0;
      cand_step = -3;
    }
    std::vector<State>& h = hist[head];
    for (int i = 0; i < M; ++i) store_state(ws, jb[i], h[i]);
    for (int c = 0; c < 3; ++c) {  // the base unknowns (the staggered scheme's at the midpoint)
      hx[head][c] = h[0][12 + c] / ode->force_scale();
      hx[head][3 + c] = h[0][15 + c] / ode->moment_scale();
    }
    head = (head + 1) % kHist;
    count = std::min(count + 1, kHist);
    if (extends && cand_step == k - 1) {  // score last step's candidates against its solution
      set_scales(ws);
      double e_best = INFINITY;
      for (int c = 0; c < kCand; ++c) {
        if (!have[c]) continue;
        const double e = scaled_distance(h, cand[c]);
        if (e < e_best) e_best = e, best = c;
      }
    }
    hist_step = k;
    hist_c0 = ws.c0;
    hist_ode = &o;
  }

  // Candidates: the last solution, and the linear prediction of warm_start.hpp: the
  // step-to-step differences of a linear, time-invariant rod share one characteristic
  // polynomial, so coefficients fitted to the base unknowns predict every segment start.
  // (Linear and quadratic extrapolation were tried: they amplify the trapezoidal rule's
  // period-2 rate mode, and the runs left the physical solution.)
  void predict() {
    cand_step = hist_step;
    have[0] = count >= 1;
    cand[0] = hist[back(0)];
    have[1] = false;
    if (count >= kHist) {
      Eigen::Matrix<double, 6 * kWindow, kOrder> A;
      Eigen::Matrix<double, 6 * kWindow, 1> b;
      auto d = [&](int i) { return hx[back(i)] - hx[back(i + 1)]; };
      for (int w = 0; w < kWindow; ++w) {
        b.segment<6>(6 * w) = d(w);
        for (int i = 0; i < kOrder; ++i) A.block<6, 1>(6 * w, i) = d(w + 1 + i);
      }
      if (b.lpNorm<Eigen::Infinity>() > 0) {
        const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 6 * kWindow, kOrder>> qr(A);
        const Eigen::Matrix<double, kOrder, 1> a = qr.solve(b);
        if (a.allFinite()) {
          have[1] = true;
          for (int j = 0; j < M; ++j) {
            State next = hist[back(0)][j];
            for (int i = 0; i < kOrder; ++i) next += a[i] * (hist[back(i)][j] - hist[back(i + 1)][j]);
            Eigen::Map<Mat3> R(next.data() + 3);
            R = so3::orthonormalize(R);
            cand[1][j] = next;
          }
        }
      }
    }
    if (!have[best]) best = 0;
  }

  void initial_guess(const Workspace& ws, const Eigen::Matrix<double, 6, 1>& xg, bool predicted) {
    if (predicted) {
      const std::vector<State>& c = cand[best];
      for (int i = 1; i < M; ++i) Y[i] = c[i];
      for (int k = 0; k < 3; ++k) {
        x[k] = c[0][12 + k] / ode->force_scale();
        x[3 + k] = c[0][15 + k] / ode->moment_scale();
      }
    } else {
      for (int i = 1; i < M; ++i) store_state(ws, jb[i], Y[i]);
      x = xg;
      if (stag) {  // its base unknowns are the first midpoint's wrench, not the base reaction
        State y0;
        store_staggered_state(ws, 0, y0);
        for (int k = 0; k < 3; ++k) {
          x[k] = y0[12 + k] / ode->force_scale();
          x[3 + k] = y0[15 + k] / ode->moment_scale();
        }
      }
    }
  }
};

CollocationSolver::CollocationSolver(const CollocationOptions& opt) : impl_(new Impl(opt)) {}
CollocationSolver::~CollocationSolver() = default;
void CollocationSolver::observe(ArcLength& ode) {
  Impl& s = *impl_;
  s.observe(ode, s.requested > 0 ? s.requested : s.opt.segments > 0 ? s.opt.segments : ode.model().N());
}
long CollocationSolver::factorizations() const { return impl_->factorizations; }

void CollocationSolver::set_segments(int M) { impl_->requested = M; }
void CollocationSolver::set_jacobian_stride(int stride) {
  if (stride < 1 || stride > 3) throw InvalidArgument("jacobian_stride must be 1, 2 or 3");
  impl_->opt.jacobian_stride = stride;
}
int CollocationSolver::jacobian_stride() const { return impl_->opt.jacobian_stride; }
void CollocationSolver::set_scheme(ArcLengthScheme scheme) { impl_->scheme_wanted = scheme; }
ArcLengthScheme CollocationSolver::scheme() const { return impl_->scheme; }
int CollocationSolver::segments() const { return impl_->M; }

SolveReport CollocationSolver::solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& xg, bool fresh) {
  Impl& s = *impl_;
  const int want = s.requested > 0 ? s.requested : s.opt.segments > 0 ? s.opt.segments : ode.model().N();
  s.prepare(ode, want);
  s.intervals = 0;
  s.lane_intervals = 0;
  const long fact0 = s.factorizations;
  const Workspace& ws = ode.workspace();
  const bool dynamic = ws.c0 != 0.0;
  const bool retry = dynamic && ws.steps_since_rest == s.solved_step && s.solved_c0 == ws.c0 &&
                     s.hist_ode == &ode;
  if (dynamic) {
    s.observe(ode, want);
    if (!retry) s.predict();
  }
  s.solved_step = dynamic ? ws.steps_since_rest : -3;
  s.solved_c0 = ws.c0;
  s.set_scales(ws);
  const bool stale = s.jac_c0 != ws.c0 || s.jac_sections != ws.sections_version || s.jac_ode != &ode;
  s.initial_guess(ws, xg, dynamic && !retry);
  if (s.stag && !ode.terms.empty())
    throw InvalidArgument("the staggered arc-length scheme does not take node terms (attach()); use "
                          "solver='collocation' or 'collocation_trapezoidal'");
  s.packed = !s.nodal && ode.terms.empty();
  if (s.packed) ode.begin_segment_sweeps(s.jb);
  s.record_pending = false;
  long iters = 0;
  int flag = s.newton(fresh || stale || retry || !dynamic, retry || !dynamic, iters);
  s.jac_c0 = ws.c0;
  s.jac_sections = ws.sections_version;
  s.jac_ode = &ode;
  if (flag != 0 && !retry && dynamic) {
    // Second attempt from the last committed state, full Newton.
    s.initial_guess(ws, xg, false);
    long more = 0;
    flag = s.newton(true, true, more);
    iters += more;
  }
  if (s.record_pending) ode.record_segment_sweep();  // the returned point's recordings
  if (s.stag) s.stag_record();
  xg = s.x;
  if (s.stag) {  // the callers' base unknowns: the base reaction (3.6)
    Vec3 n0, m0;
    s.stag_base(n0, m0);
    xg << n0 / ode.force_scale(), m0 / ode.moment_scale();
  }
  SolveReport rep;
  rep.flag = flag;
  rep.iterations = static_cast<int>(iters);
  rep.residual_evals = static_cast<int>((s.intervals + s.N - 1) / s.N);  // full-rod integrations
  rep.lane_passes = static_cast<int>((s.lane_intervals + s.N - 1) / s.N);  // full-rod lane passes
  double rmax = 0;
  for (int i = 0; i < s.n; ++i) rmax = std::max(rmax, std::isfinite(s.Rv[i]) ? std::fabs(s.Rv[i]) : INFINITY);
  rep.residual = rmax;
  rep.converged = flag == 0 && rmax <= s.opt.tol;
  rep.method = SolveMethod::Collocation;
  rep.segments = s.nodal ? s.N : s.M;
  rep.trapezoidal = s.trap;
  rep.staggered = s.stag;
  rep.jacobian_updates = static_cast<int>(s.factorizations - fact0);
  return rep;
}

}  // namespace softarm
