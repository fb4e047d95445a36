// The arc-length integration of ArcLength::rhs / integrate / tip_residual, for several guesses
// of n(0), m(0) at once (lanes.hpp). Same equations, same order of operations per lane; only
// what differs between guesses is held per lane.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <type_traits>

#include "lanes.hpp"
#include "softarm/arclength.hpp"

namespace softarm {

using namespace lanes;

// Per-slot constants of one right-hand side evaluation of all lanes. SameSlot: every lane at
// one slot (difference columns of one segment: broadcasts). PackedSlots (below): one slot per
// lane (segments integrated side by side: read from the packs of begin_segment_sweeps), and the
// lanes' trial values recorded into packs, as ArcLength::rhs records them.
struct SameSlot {
  const PointCache& c;
  const SlotHistory& h;
  const Vec3* n_act;  // actuator shares at the slot, or null
  const Vec3* m_act;
  int point;
  P3 minv_se() const { return bcast(c.minv_se); }
  P3 minv_bt() const { return bcast(c.minv_bt); }
  P3 vstar() const { return bcast(c.vstar); }
  P3 ustar() const { return bcast(c.ustar); }
  Pack rho_a() const { return splat(c.rho_a); }
  P3 rho_j() const { return bcast(c.rho_j); }
  P3 f_body() const { return bcast(c.f_body); }
  P3 l_body() const { return bcast(c.l_body); }
  P3 cv() const { return bcast(h.cv); }
  P3 cu() const { return bcast(h.cu); }
  P3 hv() const { return bcast(h.hv); }
  P3 hu() const { return bcast(h.hu); }
  P3 qh() const { return bcast(h.qh); }
  P3 wh() const { return bcast(h.wh); }
  P3 nact() const { return bcast(*n_act); }
  P3 mact() const { return bcast(*m_act); }
};

// Field offsets of the packed per-slot constants (kWidth doubles per field).
enum PackedField {
  kMinvSe = 0, kMinvBt = 3, kVstar = 6, kUstar = 9, kRhoA = 12, kRhoJ = 13, kFBody = 16, kLBody = 19,
  kCv = 22, kCu = 25, kHv = 28, kHu = 31, kQh = 34, kWh = 37, kNAct = 40, kMAct = 43, kPackedFields = 46
};
constexpr int kSlotRecFields = 12, kNodeRecFields = 30;
static_assert(sizeof(PointCache) == kCv * sizeof(double) && offsetof(PointCache, rho_a) == kRhoA * sizeof(double) &&
                  offsetof(PointCache, l_body) == kLBody * sizeof(double),
              "PointCache: the packed fields' order");
static_assert(sizeof(SlotHistory) == (kNAct - kCv) * sizeof(double) && offsetof(SlotHistory, wh) == (kWh - kCv) * sizeof(double),
              "SlotHistory: the packed fields' order");  // ev, eu, q, w; p, R, n, m, v, u, q, w

struct PackedSlots {
  const double* c;  // kPackedFields x kWidth: the lanes' constants at this evaluation
  double* rec;      // kSlotRecFields x kWidth: the lanes' slot values
  double* node;     // kNodeRecFields x kWidth: the lanes' node outputs, or null
  static Pack ld(const double* p) {
    Pack r;
    std::memcpy(&r.v, p, sizeof r.v);
    return r;
  }
  static void st(double* p, const Pack& v) { std::memcpy(p, &v.v, sizeof v.v); }
  static void st3(double* p, const P3& v) { st(p, v.x), st(p + kWidth, v.y), st(p + 2 * kWidth, v.z); }
  P3 f3(int f) const { return {ld(c + f * kWidth), ld(c + (f + 1) * kWidth), ld(c + (f + 2) * kWidth)}; }
  P3 minv_se() const { return f3(kMinvSe); }
  P3 minv_bt() const { return f3(kMinvBt); }
  P3 vstar() const { return f3(kVstar); }
  P3 ustar() const { return f3(kUstar); }
  Pack rho_a() const { return ld(c + kRhoA * kWidth); }
  P3 rho_j() const { return f3(kRhoJ); }
  P3 f_body() const { return f3(kFBody); }
  P3 l_body() const { return f3(kLBody); }
  P3 cv() const { return f3(kCv); }
  P3 cu() const { return f3(kCu); }
  P3 hv() const { return f3(kHv); }
  P3 hu() const { return f3(kHu); }
  P3 qh() const { return f3(kQh); }
  P3 wh() const { return f3(kWh); }
  P3 nact() const { return f3(kNAct); }
  P3 mact() const { return f3(kMAct); }
  void record(const Pack* y, const P3& ev, const P3& eu, const P3& v, const P3& u) const {
    st3(rec, ev), st3(rec + 3 * kWidth, eu);
    for (int i = 0; i < 6; ++i) st(rec + (6 + i) * kWidth, y[18 + i]);  // q, w
    if (!node) return;
    for (int i = 0; i < 18; ++i) st(node + i * kWidth, y[i]);  // p, R, n, m
    st3(node + 18 * kWidth, v), st3(node + 21 * kWidth, u);
    for (int i = 0; i < 6; ++i) st(node + (24 + i) * kWidth, y[18 + i]);
  }
};

struct LaneIntegrator {
  ArcLength& a;
  int lanes;

  __attribute__((flatten)) void rhs(int slot, const Pack* y, Pack* dy, int record_node, int interval = -1) {
    Workspace& ws = a.ws_;
    const bool act = ws.actuators.active;
    const SameSlot sd{ws.cache[Workspace::point_of_slot(slot)], ws.hist[slot],
                      act ? &ws.actuators.n_local[slot] : nullptr, act ? &ws.actuators.m_local[slot] : nullptr,
                      Workspace::point_of_slot(slot)};
    rhs_t(sd, y, dy, record_node, interval);
  }

  // (3.1)-(3.4), (3.8) for every lane, with the slot constants of `sd`.
  template <class Slots>
  __attribute__((always_inline)) inline void rhs_t(const Slots& sd, const Pack* y, Pack* dy, int record_node,
                                                  int interval = -1) {
    Workspace& ws = a.ws_;
    const M3 R{load3(y + 3), load3(y + 6), load3(y + 9)};
    const P3 n = load3(y + 12), m = load3(y + 15), q = load3(y + 18), w = load3(y + 21);

    // (3.8) in deviation form, less the actuators' share, as in ArcLength::rhs.
    P3 nb = transpose_times(R, n), mb = transpose_times(R, m);
    if (ws.actuators.active) {
      nb = nb - ws.load_scale * sd.nact();
      mb = mb - ws.load_scale * sd.mact();
    }
    const P3 ev = cmul(sd.minv_se(), nb) + sd.cv();
    const P3 eu = cmul(sd.minv_bt(), mb) + sd.cu();
    const P3 v = ev + sd.vstar(), u = eu + sd.ustar();
    // (3.3)
    const double c0 = ws.c0;
    const Pack c0v = splat(c0);
    const P3 vt = c0v * ev + sd.hv(), ut = c0v * eu + sd.hu(), qt = c0v * q + sd.qh(), wt = c0v * w + sd.wh();
    if constexpr (std::is_same_v<Slots, PackedSlots>) sd.record(y, ev, eu, v, u);

    const P3 ps = R * v;
    store3(dy, ps);  // (3.2) p_s = R v
    store3(dy + 3, u.z * R.c1 - u.y * R.c2);  // (3.2) R_s = R u^, by columns
    store3(dy + 6, u.x * R.c2 - u.z * R.c0);
    store3(dy + 9, u.y * R.c0 - u.x * R.c1);

    // (3.4), (3.22): known loads, then per-node terms (called lane by lane; what a term records
    // at a node is overwritten by the solver's final, scalar integration).
    const double lam = ws.load_scale;
    P3 f = lam * sd.f_body(), l = lam * sd.l_body();
    if (c0 != 0.0 && ws.has_drag) {
      const P3 qa{q.x * abs(q.x), q.y * abs(q.y), q.z * abs(q.z)};
      f = f - R * times(ws.env.drag, qa);
    }
    // (3.1) n_s = R rho A (w^ q + q_t) - f,  m_s = R rho (w^ J w + J w_t) - p_s^ n - l
    const P3 rj = sd.rho_j();
    const P3 jw = cmul(rj, w);
    const P3 inertial_m = R * (cross(w, jw) + cmul(rj, wt)) - cross(ps, n);
    const P3 inertial_n = R * (sd.rho_a() * (cross(w, q) + qt));
    P3 ns, ms;
    if (a.terms.empty()) {
      ns = inertial_n - f;
      ms = inertial_m - l;
    } else {
      if constexpr (std::is_same_v<Slots, SameSlot>) {
        const int k = sd.point;
        ns = inertial_n;
        ms = inertial_m;
        for (int i = 0; i < lanes; ++i) {
          const Mat3 Ri = lane(R, i);
          const Vec3 pi = lane(load3(y), i);
          const Vec3 vi = lane(v, i), ui = lane(u, i), qi = lane(q, i), wi = lane(w, i);
          const Vec3 vti = lane(vt, i), uti = lane(ut, i), qti = lane(qt, i), wti = lane(wt, i);
          const PointKinematics pk{k, 0.5 * k * a.model_.ds(), ws.t, &Ri, &pi, vi, ui, qi, wi, vti, uti, qti, wti, interval};
          Vec3 nsi, msi;
          if (a.terms.size() == 1 && a.terms[0]->wrench_derivative(pk, record_node, nsi, msi)) {
            set_lane(ns, i, nsi);
            set_lane(ms, i, msi);
            continue;
          }
          const Vec3 f_known = lane(f, i), l_known = lane(l, i);
          Vec3 fi = f_known, li = l_known;
          for (NodeTerm* term : a.terms) term->add(pk, f_known, l_known, record_node, fi, li);
          set_lane(ns, i, lane(ns, i) - fi);
          set_lane(ms, i, lane(ms, i) - li);
        }
      } else {
        throw InvalidArgument("PackedSlots: node terms need the scalar integration");
      }
    }
    store3(dy + 12, ns);
    store3(dy + 15, ms);
    store3(dy + 18, vt - cross(u, q) + cross(w, v));  // (3.2) q_s
    store3(dy + 21, ut - cross(u, w));                // (3.2) w_s
  }

  // positions: integrate p too (segment end states); without, p is left as it was.
  // stride 2 or 3: RK4 steps over that many intervals (see the loop), single ones at the end.
  __attribute__((flatten)) void integrate(Pack* y, int j0, int j1, bool positions, int stride = 1) {
    const double h = a.model_.ds();
    PackState k1, k2, k3, k4, tmp;
    const Pack half = splat(0.5 * h), full = splat(h), sixth = splat(h / 6.0), two = splat(2.0);
    // The position enters the right-hand side only through NodeTerms: skip it without them
    // unless the end position is asked for.
    const int i0 = a.terms.empty() && !positions ? 3 : 0;
    int j = j0;
    // Steps of `stride` intervals while they fit, then one of the two intervals left (stride 3),
    // a last single interval by classic RK4. A coarse step's midpoint stages are at the middle
    // node's slot (even length) or the middle interval's midpoint slot (odd length).
    while (stride > 1 && j + 1 < j1) {
      const int len = std::min(stride, j1 - j);
      const double hs = len * h;
      const Pack hhalf = splat(0.5 * hs), hfull = splat(hs), hsixth = splat(hs / 6.0);
      const int mid = len % 2 == 0 ? 4 * (j + len / 2) : 4 * (j + len / 2) + 1;
      rhs(4 * j, y, k1, j);
      for (int i = i0; i < kStateSize; ++i) tmp[i] = y[i] + hhalf * k1[i];
      rhs(mid, tmp, k2, -1);
      for (int i = i0; i < kStateSize; ++i) tmp[i] = y[i] + hhalf * k2[i];
      rhs(mid, tmp, k3, -1);
      for (int i = i0; i < kStateSize; ++i) tmp[i] = y[i] + hfull * k3[i];
      rhs(4 * (j + len), tmp, k4, -1);
      for (int i = i0; i < kStateSize; ++i) y[i] += hsixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
      j += len;
    }
    for (; j < j1; ++j) {  // classic RK4, as ArcLength::integrate
      rhs(4 * j, y, k1, j);
      for (int i = i0; i < kStateSize; ++i) tmp[i] = y[i] + half * k1[i];
      rhs(4 * j + 1, tmp, k2, -1);
      for (int i = i0; i < kStateSize; ++i) tmp[i] = y[i] + half * k2[i];
      rhs(4 * j + 2, tmp, k3, -1);
      for (int i = i0; i < kStateSize; ++i) tmp[i] = y[i] + full * k3[i];
      rhs(4 * j + 3, tmp, k4, -1);
      for (int i = i0; i < kStateSize; ++i) y[i] += sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
    }
  }

  // RK4 over different segments at once (lane l: len[l] intervals), with packed constants
  // `cst` and recordings `srec`, `nrec` laid out per interval t and stage as begin_segment_sweeps
  // packs them. A lane whose segment has ended keeps its end state.
  __attribute__((flatten)) void integrate_segments(Pack* y, const int* len, int steps, const double* cst,
                                                   double* srec, double* nrec) {
    const double h = a.model_.ds();
    PackState k1, k2, k3, k4, tmp, keep;
    const Pack half = splat(0.5 * h), full = splat(h), sixth = splat(h / 6.0), two = splat(2.0);
    constexpr int C = kPackedFields * kWidth, S = kSlotRecFields * kWidth;
    for (int t = 0; t < steps; ++t) {
      bool ended = false;
      for (int l = 0; l < lanes; ++l) ended = ended || t >= len[l];
      if (ended)
        for (int i = 0; i < kStateSize; ++i) keep[i] = y[i];
      const double* c = cst + static_cast<size_t>(4 * t) * C;
      double* r = srec + static_cast<size_t>(4 * t) * S;
      rhs_t(PackedSlots{c, r, nrec + static_cast<size_t>(t) * kNodeRecFields * kWidth}, y, k1, -1);
      for (int i = 0; i < kStateSize; ++i) tmp[i] = y[i] + half * k1[i];
      rhs_t(PackedSlots{c + C, r + S, nullptr}, tmp, k2, -1);
      for (int i = 0; i < kStateSize; ++i) tmp[i] = y[i] + half * k2[i];
      rhs_t(PackedSlots{c + 2 * C, r + 2 * S, nullptr}, tmp, k3, -1);
      for (int i = 0; i < kStateSize; ++i) tmp[i] = y[i] + full * k3[i];
      rhs_t(PackedSlots{c + 3 * C, r + 3 * S, nullptr}, tmp, k4, -1);
      for (int i = 0; i < kStateSize; ++i) y[i] += sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
      if (ended)
        for (int l = 0; l < lanes; ++l)
          if (t >= len[l])
            for (int i = 0; i < kStateSize; ++i) y[i].set(l, keep[i].get(l));
    }
  }

  // (3.7) with the tip load, as ArcLength::tip_residual.
  void tip_residual(const Pack* y, P3& rn, P3& rm) {
    const Workspace& ws = a.ws_;
    const int N = a.model_.N();
    const M3 R{load3(y + 3), load3(y + 6), load3(y + 9)};
    const P3 nL = load3(y + 12), mL = load3(y + 15), qL = load3(y + 18), wL = load3(y + 21);
    const double lam = ws.load_scale;
    P3 f_tip = bcast(lam * ws.tip.force);
    if (ws.tip.mass > 0) {
      const P3 qt = ws.c0 * qL + ws.hist[4 * N].qh;
      f_tip = f_tip + ws.tip.mass * (bcast(lam * ws.env.gravity) - R * (cross(wL, qL) + qt));
    }
    rn = (nL - f_tip - R * ws.tip.follower_force) / a.f_c_;
    rm = (mL - lam * ws.tip.moment - R * ws.tip.follower_moment) / a.m_c_;
  }
};

bool ArcLength::residual_lanes(const double* x, double* r, int lanes) {
  if (lanes < 1 || lanes > kMaxLanes) throw InvalidArgument("residual_lanes: lanes must be in 1..kMaxLanes");
  const RodSpec& spec = model_.spec();
  PackState y;
  // (3.5), (3.6) per lane; unused lanes repeat the first guess.
  for (int i = 0; i < 3; ++i) y[i] = splat(spec.p0[i]);
  for (int i = 0; i < 9; ++i) y[3 + i] = splat(spec.R0.data()[i]);
  for (int i = 0; i < 6; ++i) y[18 + i] = splat(0.0);
  for (int l = 0; l < kWidth; ++l) {
    const double* xl = x + 6 * (l < lanes ? l : 0);
    for (int i = 0; i < 3; ++i) {
      y[12 + i].set(l, f_c_ * xl[i]);
      y[15 + i].set(l, m_c_ * xl[3 + i]);
    }
  }
  LaneIntegrator li{*this, lanes};
  li.integrate(y, 0, model_.N(), false);
  P3 rn, rm;
  li.tip_residual(y, rn, rm);
  bool ok = true;
  for (int l = 0; l < lanes; ++l) {
    const Vec3 a = lane(rn, l), b = lane(rm, l);
    for (int i = 0; i < 3; ++i) {
      r[6 * l + i] = a[i];
      r[6 * l + 3 + i] = b[i];
    }
    for (int i = 0; i < 6; ++i) ok = ok && std::isfinite(r[6 * l + i]);
  }
  return ok;
}

bool ArcLength::integrate_lanes(int j0, int j1, State* y, int lanes, int stride) {
  if (stride < 1 || stride > 3) throw InvalidArgument("integrate_lanes: stride must be 1, 2 or 3");
  if (lanes < 1 || lanes > kMaxLanes) throw InvalidArgument("integrate_lanes: lanes must be in 1..kMaxLanes");
  if (j0 < 0 || j1 > model_.N() || j0 > j1) throw InvalidArgument("integrate_lanes: need 0 <= j0 <= j1 <= N");
  PackState p;
  for (int i = 0; i < kStateSize; ++i)  // unused lanes repeat the first state
    for (int l = 0; l < kWidth; ++l) p[i].set(l, y[l < lanes ? l : 0][i]);
  LaneIntegrator li{*this, lanes};
  li.integrate(p, j0, j1, true, stride);
  bool ok = true;
  for (int l = 0; l < lanes; ++l) {
    for (int i = 0; i < kStateSize; ++i) y[l][i] = p[i].get(l);
    ok = ok && y[l].allFinite();
  }
  return ok;
}

void ArcLength::node_rate_lanes(int j, const State* y, State* dy, int lanes, int interval) {
  if (lanes < 1 || lanes > kMaxLanes) throw InvalidArgument("node_rate_lanes: lanes must be in 1..kMaxLanes");
  if (j < 0 || j > model_.N()) throw InvalidArgument("node_rate_lanes: need 0 <= j <= N");
  PackState p, dp;
  for (int i = 0; i < kStateSize; ++i)  // unused lanes repeat the first state
    for (int l = 0; l < kWidth; ++l) p[i].set(l, y[l < lanes ? l : 0][i]);
  LaneIntegrator li{*this, lanes};
  li.rhs(j < model_.N() ? 4 * j : 4 * model_.N(), p, dp, -1, interval);
  for (int l = 0; l < lanes; ++l)
    for (int i = 0; i < kStateSize; ++i) dy[l][i] = dp[i].get(l);
}

void ArcLength::begin_segment_sweeps(const std::vector<int>& jb) {
  const int M = static_cast<int>(jb.size()) - 1, groups = (M + kWidth - 1) / kWidth;
  if (jb != seg_jb_) {  // sizes for this grouping (a change of segments: allocates)
    seg_jb_ = jb;
    seg_len_ = 0;
    for (int i = 0; i < M; ++i) seg_len_ = std::max(seg_len_, jb[i + 1] - jb[i]);
    const size_t evals = static_cast<size_t>(groups) * seg_len_ * 4;
    seg_const_.assign(evals * kPackedFields * kWidth, 0.0);
    seg_slot_rec_.assign(evals * kSlotRecFields * kWidth, 0.0);
    seg_node_rec_.assign(static_cast<size_t>(groups) * seg_len_ * kNodeRecFields * kWidth, 0.0);
  }
  const Workspace& ws = ws_;
  const bool act = ws.actuators.active;
  for (int g = 0; g < groups; ++g)
    for (int l = 0; l < kWidth; ++l) {
      // An idle lane (past its segment's end, or beyond the last segment) reads valid data:
      // its segment's last interval.
      const int i = std::min(g * kWidth + l, M - 1), n = jb[i + 1] - jb[i];
      for (int t = 0; t < seg_len_; ++t)
        for (int st = 0; st < 4; ++st) {
          const int slot = 4 * (jb[i] + std::min(t, n - 1)) + st;
          // PointCache and SlotHistory hold their fields in the packed order (static_asserts
          // above): copied as flat arrays.
          const double* c = reinterpret_cast<const double*>(&ws.cache[Workspace::point_of_slot(slot)]);
          const double* h = reinterpret_cast<const double*>(&ws.hist[slot]);
          double* o = &seg_const_[((static_cast<size_t>(g) * seg_len_ + t) * 4 + st) * kPackedFields * kWidth] + l;
          for (int f = 0; f < kCv; ++f) o[f * kWidth] = c[f];
          for (int f = 0; f < kNAct - kCv; ++f) o[(kCv + f) * kWidth] = h[f];
          for (int k = 0; k < 3; ++k) {
            o[(kNAct + k) * kWidth] = act ? ws.actuators.n_local[slot][k] : 0.0;
            o[(kMAct + k) * kWidth] = act ? ws.actuators.m_local[slot][k] : 0.0;
          }
        }
    }
}

bool ArcLength::integrate_segment_group(int g, State* y) {
  if (!terms.empty()) throw InvalidArgument("integrate_segment_group: node terms need integrate()");
  const int M = static_cast<int>(seg_jb_.size()) - 1;
  if (g < 0 || g * kWidth >= M) throw InvalidArgument("integrate_segment_group: no such group");
  const int lanes = std::min(kWidth, M - g * kWidth);
  int len[kWidth];
  for (int l = 0; l < lanes; ++l) len[l] = seg_jb_[g * kWidth + l + 1] - seg_jb_[g * kWidth + l];
  PackState p;
  for (int i = 0; i < kStateSize; ++i)  // unused lanes repeat the first state
    for (int l = 0; l < kWidth; ++l) p[i].set(l, y[l < lanes ? l : 0][i]);
  LaneIntegrator li{*this, lanes};
  const size_t e = static_cast<size_t>(g) * seg_len_ * 4;
  li.integrate_segments(p, len, seg_len_, &seg_const_[e * kPackedFields * kWidth],
                        &seg_slot_rec_[e * kSlotRecFields * kWidth],
                        &seg_node_rec_[static_cast<size_t>(g) * seg_len_ * kNodeRecFields * kWidth]);
  bool ok = true;
  for (int l = 0; l < lanes; ++l) {
    for (int i = 0; i < kStateSize; ++i) y[l][i] = p[i].get(l);
    ok = ok && y[l].allFinite();
  }
  return ok;
}

void ArcLength::record_segment_sweep() {
  Workspace& ws = ws_;
  NodeStates& tr = ws.trial;
  const int M = static_cast<int>(seg_jb_.size()) - 1;
  for (int i = 0; i < M; ++i) {
    const int g = i / kWidth, l = i % kWidth;
    for (int t = 0; t < seg_jb_[i + 1] - seg_jb_[i]; ++t) {
      const int j = seg_jb_[i] + t;
      for (int st = 0; st < 4; ++st) {
        const double* r = &seg_slot_rec_[((static_cast<size_t>(g) * seg_len_ + t) * 4 + st) * kSlotRecFields * kWidth];
        auto get = [&](int f) { return Vec3(r[f * kWidth + l], r[(f + 1) * kWidth + l], r[(f + 2) * kWidth + l]); };
        ws.slot_trial[4 * j + st] = SlotValues{get(0), get(3), get(6), get(9)};
      }
      const double* nr = &seg_node_rec_[(static_cast<size_t>(g) * seg_len_ + t) * kNodeRecFields * kWidth];
      auto get = [&](int f) { return Vec3(nr[f * kWidth + l], nr[(f + 1) * kWidth + l], nr[(f + 2) * kWidth + l]); };
      tr.p[j] = get(0);
      for (int c = 0; c < 3; ++c) tr.R[j].col(c) = get(3 + 3 * c);
      tr.n[j] = get(12), tr.m[j] = get(15), tr.v[j] = get(18), tr.u[j] = get(21), tr.q[j] = get(24), tr.w[j] = get(27);
    }
  }
}

}  // namespace softarm
