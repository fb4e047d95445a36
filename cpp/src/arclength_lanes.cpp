// The arc-length integration of ArcLength::rhs / integrate / tip_residual, for several guesses
// of n(0), m(0) at once (lanes.hpp). Same equations, same order of operations per lane; only
// what differs between guesses is held per lane.
#include <cmath>

#include "lanes.hpp"
#include "softarm/arclength.hpp"

namespace softarm {

using namespace lanes;

struct LaneIntegrator {
  ArcLength& a;
  int lanes;

  __attribute__((flatten)) void rhs(int slot, const Pack* y, Pack* dy, int record_node) {
    Workspace& ws = a.ws_;
    const int k = Workspace::point_of_slot(slot);
    const PointCache& c = ws.cache[k];
    const SlotHistory& h = ws.hist[slot];
    const M3 R{load3(y + 3), load3(y + 6), load3(y + 9)};
    const P3 n = load3(y + 12), m = load3(y + 15), q = load3(y + 18), w = load3(y + 21);

    // (3.8) in deviation form, less the actuators' share, as in ArcLength::rhs.
    P3 nb = transpose_times(R, n), mb = transpose_times(R, m);
    if (ws.actuators.active) {
      nb = nb - ws.load_scale * ws.actuators.n_local[slot];
      mb = mb - ws.load_scale * ws.actuators.m_local[slot];
    }
    const P3 ev = cmul(c.minv_se, nb) + h.cv;
    const P3 eu = cmul(c.minv_bt, mb) + h.cu;
    const P3 v = ev + c.vstar, u = eu + c.ustar;
    // (3.3)
    const double c0 = ws.c0;
    const Pack c0v = splat(c0);
    const P3 vt = c0v * ev + h.hv, ut = c0v * eu + h.hu, qt = c0v * q + h.qh, wt = c0v * w + h.wh;

    const P3 ps = R * v;
    store3(dy, ps);  // (3.2) p_s = R v
    store3(dy + 3, u.z * R.c1 - u.y * R.c2);  // (3.2) R_s = R u^, by columns
    store3(dy + 6, u.x * R.c2 - u.z * R.c0);
    store3(dy + 9, u.y * R.c0 - u.x * R.c1);

    // (3.4), (3.22): known loads, then per-node terms (called lane by lane; what a term records
    // at a node is overwritten by the solver's final, scalar integration).
    const double lam = ws.load_scale;
    P3 f = bcast(lam * c.f_body), l = bcast(lam * c.l_body);
    if (c0 != 0.0 && ws.has_drag) {
      const P3 qa{q.x * abs(q.x), q.y * abs(q.y), q.z * abs(q.z)};
      f = f - R * times(ws.env.drag, qa);
    }
    // (3.1) n_s = R rho A (w^ q + q_t) - f,  m_s = R rho (w^ J w + J w_t) - p_s^ n - l
    const P3 jw = cmul(c.rho_j, w);
    const P3 inertial_m = R * (cross(w, jw) + cmul(c.rho_j, wt)) - cross(ps, n);
    const P3 inertial_n = R * (c.rho_a * (cross(w, q) + qt));
    P3 ns, ms;
    if (a.terms.empty()) {
      ns = inertial_n - f;
      ms = inertial_m - l;
    } else {
      ns = inertial_n;
      ms = inertial_m;
      for (int i = 0; i < lanes; ++i) {
        const Mat3 Ri = lane(R, i);
        const Vec3 pi = lane(load3(y), i);
        const Vec3 vi = lane(v, i), ui = lane(u, i), qi = lane(q, i), wi = lane(w, i);
        const Vec3 vti = lane(vt, i), uti = lane(ut, i), qti = lane(qt, i), wti = lane(wt, i);
        const PointKinematics pk{k, 0.5 * k * a.model_.ds(), ws.t, &Ri, &pi, vi, ui, qi, wi, vti, uti, qti, wti};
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
    }
    store3(dy + 12, ns);
    store3(dy + 15, ms);
    store3(dy + 18, vt - cross(u, q) + cross(w, v));  // (3.2) q_s
    store3(dy + 21, ut - cross(u, w));                // (3.2) w_s
  }

  // positions: integrate p too (segment end states); without, p is left as it was.
  __attribute__((flatten)) void integrate(Pack* y, int j0, int j1, bool positions) {
    const double h = a.model_.ds();
    PackState k1, k2, k3, k4, tmp;
    const Pack half = splat(0.5 * h), full = splat(h), sixth = splat(h / 6.0), two = splat(2.0);
    // The position enters the right-hand side only through NodeTerms: skip it without them
    // unless the end position is asked for.
    const int i0 = a.terms.empty() && !positions ? 3 : 0;
    for (int j = j0; j < j1; ++j) {  // classic RK4, as ArcLength::integrate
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

bool ArcLength::integrate_lanes(int j0, int j1, State* y, int lanes) {
  if (lanes < 1 || lanes > kMaxLanes) throw InvalidArgument("integrate_lanes: lanes must be in 1..kMaxLanes");
  if (j0 < 0 || j1 > model_.N() || j0 > j1) throw InvalidArgument("integrate_lanes: need 0 <= j0 <= j1 <= N");
  PackState p;
  for (int i = 0; i < kStateSize; ++i)  // unused lanes repeat the first state
    for (int l = 0; l < kWidth; ++l) p[i].set(l, y[l < lanes ? l : 0][i]);
  LaneIntegrator li{*this, lanes};
  li.integrate(p, j0, j1, true);
  bool ok = true;
  for (int l = 0; l < lanes; ++l) {
    for (int i = 0; i < kStateSize; ++i) y[l][i] = p[i].get(l);
    ok = ok && y[l].allFinite();
  }
  return ok;
}

void ArcLength::node_rate_lanes(int j, const State* y, State* dy, int lanes) {
  if (lanes < 1 || lanes > kMaxLanes) throw InvalidArgument("node_rate_lanes: lanes must be in 1..kMaxLanes");
  if (j < 0 || j > model_.N()) throw InvalidArgument("node_rate_lanes: need 0 <= j <= N");
  PackState p, dp;
  for (int i = 0; i < kStateSize; ++i)  // unused lanes repeat the first state
    for (int l = 0; l < kWidth; ++l) p[i].set(l, y[l < lanes ? l : 0][i]);
  LaneIntegrator li{*this, lanes};
  li.rhs(j < model_.N() ? 4 * j : 4 * model_.N(), p, dp, -1);
  for (int l = 0; l < lanes; ++l)
    for (int i = 0; i < kStateSize; ++i) dy[l][i] = dp[i].get(l);
}

}  // namespace softarm
