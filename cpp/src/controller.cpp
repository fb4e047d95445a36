// Decentralized inverse-dynamics configuration tracking, (3.10)-(3.19); see controller.hpp.
#include "softarm/controller.hpp"

#include <algorithm>

namespace softarm {

void TrackingReference::resize(int nn) {
  for (auto* a : {&v, &v_t, &v_tt, &u, &u_t, &u_tt}) a->assign(nn, Vec3::Zero());
  for (auto& x : v) x = Vec3(0, 0, 1);
}

TrackingController::TrackingController(Simulator& sim, TrackingLaw law_, Feedforward ff)
    : law(law_), feedforward(ff), sim_(sim), model_(sim.model()), ws_(sim.workspace()),
      nn_(sim.model().n_nodes()) {
  ref_.resize(nn_);
  for (int j = 0; j < nn_; ++j) {
    ref_.v[j] = model_.v_star(2 * j);
    ref_.u[j] = model_.u_star(2 * j);
  }
  for (auto* a : {&v1, &p1, &v2, &p2, &active}) a->assign(nn_, 1.0);
  for (auto* a : {&f_a, &l_a, &v_cmd, &u_cmd, &vt1_, &vt2_, &vtt1_, &ut1_, &ut2_, &utt1_, &rv1_,
                  &rv2_, &rvt1_, &rvt2_, &rvtt1_, &ru1_, &ru2_, &rut1_, &rut2_, &rutt1_, &rv0_,
                  &rvt0_, &rvtt0_, &ru0_, &rut0_, &rutt0_, &hvt0_, &hut0_, &nd_, &md_})
    a->assign(nn_, Vec3::Zero());
  rv0_ = ref_.v;
  ru0_ = ref_.u;
  pt_.assign(2 * nn_ - 1, PointData{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
                                     Vec3::Zero(), 0.0, true});
  sl_n_.assign(nn_, Vec3::Zero());
  node_law_.resize(nn_);
  for (auto* a : {&node_law_v1_, &node_law_p1_, &node_law_v2_, &node_law_p2_}) a->assign(nn_, 0.0);
  sl_m_.assign(nn_, Vec3::Zero());
  sim.add_term(this);
}

double TrackingController::coef(const std::vector<double>& a, int k) const {
  const int j = k / 2;
  return (k % 2 == 0) ? a[j] : 0.5 * (a[j] + a[j + 1]);
}

void TrackingController::gains_at(int k, Vec3& km1, Vec3& kv1, Vec3& kp1, Vec3& km2, Vec3& kv2,
                                  Vec3& kp2) const {
  // (3.11): gains from the current section at point k (area updates included).
  const SectionProps& s = ws_.sec[k];
  const PointCache& c = ws_.cache[k];
  km1 = Vec3::Constant(c.rho_a);
  km2 = c.rho_j;
  kv1 = coef(v1, k) * s.b_se;
  kp1 = coef(p1, k) * s.k_se;
  kv2 = coef(v2, k) * s.b_bt;
  kp2 = coef(p2, k) * s.k_bt;
}

void TrackingController::closed_loop_gains(int j, double* kv6, double* kp6) const {
  Vec3 km1, kv1, kp1, km2, kv2, kp2;
  gains_at(2 * j, km1, kv1, kp1, km2, kv2, kp2);
  for (int i = 0; i < 3; ++i) {  // (3.19): Hadamard division by K_m
    kv6[i] = kv1[i] / km1[i];
    kp6[i] = kp1[i] / km1[i];
    kv6[3 + i] = kv2[i] / km2[i];
    kp6[3 + i] = kp2[i] / km2[i];
  }
}

void TrackingController::shift_history() {
  // The step solved last was committed: its values become history (BDF (3.3) applied to v_t,
  // and to the reference samples).
  std::swap(vt2_, vt1_);
  std::swap(ut2_, ut1_);
  for (int j = 0; j < nn_; ++j) {
    const SlotValues& rate = ws_.slot_rate[ws_.node_slot(j)];
    vt1_[j] = rate.ev;
    ut1_[j] = rate.eu;
    vtt1_[j] = c0_pending_ * rate.ev + hvt0_[j];
    utt1_[j] = c0_pending_ * rate.eu + hut0_[j];
  }
  // Shift the reference samples by swapping buffers (no allocation); the *0_ arrays are
  // recomputed by compute_targets before use.
  std::swap(rv2_, rv1_);
  std::swap(rv1_, rv0_);
  std::swap(ru2_, ru1_);
  std::swap(ru1_, ru0_);
  std::swap(rvt2_, rvt1_);
  std::swap(rvt1_, rvt0_);
  std::swap(rut2_, rut1_);
  std::swap(rut1_, rut0_);
  std::swap(rvtt1_, rvtt0_);
  std::swap(rutt1_, rutt0_);
}

void TrackingController::predict_base(const Vec3& nd0, const Vec3& md0) {
  // With the inverse-dynamics law n - R N^d and m - R M^d are constant along s, so the base
  // wrench is known in advance: n(0) = R0 N^d(0), m(0) = R0 M^d(0). Handing it to the shooting
  // solver as its starting guess makes the step converge at once.
  if (law != TrackingLaw::InverseDynamics) return;
  const Mat3& R0 = model_.spec().R0;
  Eigen::Matrix<double, 6, 1> x;
  x.head<3>() = R0 * nd0 / sim_.force_scale();
  x.tail<3>() = R0 * md0 / sim_.moment_scale();
  ws_.warm_start.set_next(x);
}

void TrackingController::prepare_static() {
  // The targets are formed at the first evaluation of the static solve, once the simulator has
  // refreshed the sections (area changes) and caches; the base wrench guess uses the section
  // of node 0 at its current scale.
  static_mode_ = true;
  targets_ready_ = false;
  const SectionProps s0 = model_.section(0, ws_.dim_scale[0]);
  predict_base(s0.k_se.cwiseProduct(ref_.v[0] - model_.v_star(0)),
               s0.k_bt.cwiseProduct(ref_.u[0] - model_.u_star(0)));
}

void TrackingController::begin_step(double, double) {
  static_mode_ = false;
  targets_ready_ = true;
  const long s = ws_.steps_since_rest;
  if (s == 0) {
    // From rest: rod and reference at rest before the first step (histories of the time
    // derivatives zero; the reference sample before it is the last one used, e.g. the one of a
    // static solve at the reference).
    for (int j = 0; j < nn_; ++j) {
      vt1_[j] = vt2_[j] = vtt1_[j] = ut1_[j] = ut2_[j] = utt1_[j] = Vec3::Zero();
      rvt1_[j] = rvt2_[j] = rvtt1_[j] = rut1_[j] = rut2_[j] = rutt1_[j] = Vec3::Zero();
      rv1_[j] = rv2_[j] = have_pending_ ? rv0_[j] : ref_.v[j];
      ru1_[j] = ru2_[j] = have_pending_ ? ru0_[j] : ref_.u[j];
    }
  } else if (s == seen_steps_ + 1) {
    shift_history();
  }  // else: the same step again after a failed solve, histories unchanged
  seen_steps_ = s;
  compute_targets(true);
  predict_base(nd_[0], md_[0]);
}

void TrackingController::refresh_node_law(double c0) {
  if (c0 == node_law_c0_ && node_law_sections_ == ws_.sections_version && node_law_v1_ == v1 &&
      node_law_p1_ == p1 && node_law_v2_ == v2 && node_law_p2_ == p2)
    return;
  node_law_c0_ = c0;
  node_law_sections_ = ws_.sections_version;
  // Same sizes: the copies do not allocate.
  node_law_v1_ = v1, node_law_p1_ = p1, node_law_v2_ = v2, node_law_p2_ = p2;
  for (int j = 0; j < nn_; ++j) {
    const int k = 2 * j;
    Vec3 km1, kv1, kp1, km2, kv2, kp2;
    gains_at(k, km1, kv1, kp1, km2, kv2, kp2);
    NodeLaw& g = node_law_[j];
    const Vec3 den_v = (km1 * (c0 * c0) + kv1 * c0 + kp1).cwiseInverse();
    const Vec3 den_u = (km2 * (c0 * c0) + kv2 * c0 + kp2).cwiseInverse();
    g.a_v = km1.cwiseProduct(den_v), g.b_v = kv1.cwiseProduct(den_v), g.p_v = kp1.cwiseProduct(den_v);
    g.a_u = km2.cwiseProduct(den_u), g.b_u = kv2.cwiseProduct(den_u), g.p_u = kp2.cwiseProduct(den_u);
    const SectionProps& sec = ws_.sec[k];
    g.k_se = sec.k_se, g.b_se = sec.b_se, g.k_bt = sec.k_bt, g.b_bt = sec.b_bt;
    g.vstar = model_.v_star(k), g.ustar = model_.u_star(k);
  }
}

void TrackingController::compute_targets(bool dynamic) {
  const double c0 = dynamic ? ws_.c0 : 0.0, c1 = dynamic ? ws_.c1 : 0.0;
  const double c2 = dynamic ? ws_.c2 : 0.0, d1 = dynamic ? ws_.d1 : 0.0;
  const bool bdf = feedforward == Feedforward::Bdf;
  if (law == TrackingLaw::InverseDynamics) refresh_node_law(c0);
  for (int j = 0; j < nn_; ++j) {
    rv0_[j] = ref_.v[j];
    ru0_[j] = ref_.u[j];
    if (!dynamic) {
      rvt0_[j] = rvtt0_[j] = rut0_[j] = rutt0_[j] = Vec3::Zero();
    } else if (bdf) {
      // (3.3) applied to the reference samples: the feedforward the time discretization sees.
      rvt0_[j] = c0 * rv0_[j] + c1 * rv1_[j] + c2 * rv2_[j] + d1 * rvt1_[j];
      rut0_[j] = c0 * ru0_[j] + c1 * ru1_[j] + c2 * ru2_[j] + d1 * rut1_[j];
      rvtt0_[j] = c0 * rvt0_[j] + c1 * rvt1_[j] + c2 * rvt2_[j] + d1 * rvtt1_[j];
      rutt0_[j] = c0 * rut0_[j] + c1 * rut1_[j] + c2 * rut2_[j] + d1 * rutt1_[j];
    } else {
      rvt0_[j] = ref_.v_t[j];
      rvtt0_[j] = ref_.v_tt[j];
      rut0_[j] = ref_.u_t[j];
      rutt0_[j] = ref_.u_tt[j];
    }
    // History part of v_tt = c0 v_t + (c1 v_t^{i-1} + c2 v_t^{i-2} + d1 v_tt^{i-1}), (3.3).
    hvt0_[j] = c1 * vt1_[j] + c2 * vt2_[j] + d1 * vtt1_[j];
    hut0_[j] = c1 * ut1_[j] + c2 * ut2_[j] + d1 * utt1_[j];
    if (law != TrackingLaw::InverseDynamics) continue;

    const NodeLaw& g = node_law_[j];
    const Vec3 hv = dynamic ? ws_.hist[ws_.node_slot(j)].hv : Vec3::Zero();
    const Vec3 hu = dynamic ? ws_.hist[ws_.node_slot(j)].hu : Vec3::Zero();
    // (3.17) with v_t = c0 x + hv, v_tt = c0^2 x + c0 hv + hvt, x = v - v*, solved for x.
    const Vec3 xv = g.a_v.cwiseProduct(rvtt0_[j] - c0 * hv - hvt0_[j]) + g.b_v.cwiseProduct(rvt0_[j] - hv) +
                    g.p_v.cwiseProduct(rv0_[j] - g.vstar);
    const Vec3 xu = g.a_u.cwiseProduct(rutt0_[j] - c0 * hu - hut0_[j]) + g.b_u.cwiseProduct(rut0_[j] - hu) +
                    g.p_u.cwiseProduct(ru0_[j] - g.ustar);
    v_cmd[j] = g.vstar + xv;
    u_cmd[j] = g.ustar + xu;
    // Local internal wrench of (3.8) at the commanded strains.
    nd_[j] = g.k_se.cwiseProduct(xv) + g.b_se.cwiseProduct(c0 * xv + hv);
    md_[j] = g.k_bt.cwiseProduct(xu) + g.b_bt.cwiseProduct(c0 * xu + hu);
  }
  // Per evaluation point: actuation flag, N^d, M^d (linear between nodes), slopes per interval.
  const double inv_ds = 1.0 / model_.ds();
  for (int k = 0; k < 2 * nn_ - 1; ++k) {
    const int j = k / 2;
    const bool mid = (k & 1) != 0;
    PointData& d = pt_[k];
    d.on = mid ? (active[j] > 0.5 && active[j + 1] > 0.5) : active[j] > 0.5;
    d.nd = mid ? Vec3(0.5 * (nd_[j] + nd_[j + 1])) : nd_[j];
    d.md = mid ? Vec3(0.5 * (md_[j] + md_[j + 1])) : md_[j];
    if (sections_seen_ != ws_.sections_version) {  // section data change only with the area
      d.k_se = ws_.sec[k].k_se;
      d.b_se = ws_.sec[k].b_se;
      d.vstar = ws_.cache[k].vstar;
      d.rho_j = ws_.cache[k].rho_j;
      d.rho_a = ws_.cache[k].rho_a;
    }
  }
  sections_seen_ = ws_.sections_version;
  for (int j = 0; j + 1 < nn_; ++j) {
    sl_n_[j] = (nd_[j + 1] - nd_[j]) * inv_ds;
    sl_m_[j] = (md_[j + 1] - md_[j]) * inv_ds;
  }
  c0_pending_ = c0;
  have_pending_ = true;
  // The distal actuator holds the tip wrench of the commanded strains (follower, local frame).
  const bool tip_on = law == TrackingLaw::InverseDynamics && active[nn_ - 1] > 0.5;
  ws_.tip.follower_force = tip_on ? nd_[nn_ - 1] : Vec3::Zero();
  ws_.tip.follower_moment = tip_on ? md_[nn_ - 1] : Vec3::Zero();
}

void TrackingController::ensure_targets() {
  if (ws_.c0 == 0.0 && !static_mode_) {  // a static solve without prepare_static()
    static_mode_ = true;
    targets_ready_ = false;
  }
  if (!targets_ready_) {
    compute_targets(false);
    targets_ready_ = true;
  }
}

int TrackingController::interval_of(const PointKinematics& pk, int record_node) const {
  // Interval whose piecewise-linear N^d, M^d this evaluation belongs to: the caller's, where
  // it says (the trapezoidal rule in arc length evaluates a node for each side: with one slope
  // for both, a jump of M^d at a node was integrated by halves into the wrong intervals and
  // Newton's difference Jacobian, evaluated without recording, saw another slope than the
  // residual). Else an RK4 stage: the first stage of interval j is the node evaluation of
  // node j (record_node >= 0); the last stage of interval j - 1 is node j with record_node = -1.
  const int k = pk.point;
  if (pk.interval >= 0) return std::clamp(pk.interval, 0, nn_ - 2);
  // Node 0 has no interval before it: the collocation solvers evaluate a node's rate without
  // recording (record_node = -1) in their difference Jacobians, also at node 0 (found by
  // AddressSanitizer: interval -1 read out of bounds).
  const int j = k / 2;
  if (k & 1) return j;
  const int iv = (record_node >= 0 && j < nn_ - 1) ? j : j - 1;
  return std::clamp(iv, 0, nn_ - 2);
}

bool TrackingController::prescribes_wrench() const {
  if (law != TrackingLaw::InverseDynamics) return false;
  return std::all_of(active.begin(), active.end(), [](double a) { return a > 0.5; });
}

bool TrackingController::wrench_derivative(const PointKinematics& pk, int record_node, Vec3& n_s,
                                           Vec3& m_s) {
  if (law != TrackingLaw::InverseDynamics) return false;
  ensure_targets();
  const PointData& d = pt_[pk.point];
  if (!d.on) return false;  // failed actuator: the rod's own (3.1) with the known loads
  const int iv = interval_of(pk, record_node);
  const Mat3& R = *pk.R;
  n_s = R * (pk.u.cross(d.nd) + sl_n_[iv]);
  m_s = R * (pk.u.cross(d.md) + sl_m_[iv]);
  return true;
}

void TrackingController::add(const PointKinematics& pk, const Vec3& f_known, const Vec3& l_known,
                             int record_node, Vec3& f, Vec3& l) {
  ensure_targets();
  const int k = pk.point;
  const PointData& d = pt_[k];
  if (!d.on) {
    if (record_node >= 0) {
      f_a[record_node].setZero();
      l_a[record_node].setZero();
      if (record_node == nn_ - 1) tip_force.setZero(), tip_moment.setZero();
    }
    return;
  }
  const int j = k / 2;
  const bool mid = (k & 1) != 0;
  const Mat3& R = *pk.R;
  Vec3 a, b;  // local-frame loads; the applied loads are R a - f_known, R b - l_known
  if (law == TrackingLaw::Literal) {
    const SectionProps& s = ws_.sec[k];
    const PointCache& c = ws_.cache[k];
    const double cv1 = coef(v1, k), cp1 = coef(p1, k), cv2 = coef(v2, k), cp2 = coef(p2, k);
    auto at = [&](const std::vector<Vec3>& x) -> Vec3 { return mid ? Vec3(0.5 * (x[j] + x[j + 1])) : x[j]; };
    // (3.10) as printed: f_a = R [K_m1 vbar_tt + K_v1 (vbar_t - v_t) + K_p1 (vbar - v)] - f_l - f_e
    a = c.rho_a * at(rvtt0_) + cv1 * s.b_se.cwiseProduct(at(rvt0_) - pk.vt) +
        cp1 * s.k_se.cwiseProduct(at(rv0_) - pk.v);
    b = c.rho_j.cwiseProduct(at(rutt0_)) + cv2 * s.b_bt.cwiseProduct(at(rut0_) - pk.ut) +
        cp2 * s.k_bt.cwiseProduct(at(ru0_) - pk.u);
  } else {
    const int iv = interval_of(pk, record_node);
    // Current local internal force from (3.8) inverted: R^T n = K_se (v - v*) + B_se v_t.
    const Vec3 nloc = d.k_se.cwiseProduct(pk.v - d.vstar) + d.b_se.cwiseProduct(pk.vt);
    // (3.1) solved for the load that gives n = R N^d, m = R M^d (closed loop (3.17));
    // p_s^ n = R (v^ R^T n).
    a = d.rho_a * (pk.w.cross(pk.q) + pk.qt) - pk.u.cross(d.nd) - sl_n_[iv];
    b = pk.w.cross(d.rho_j.cwiseProduct(pk.w)) + d.rho_j.cwiseProduct(pk.wt) - pk.u.cross(d.md) -
        sl_m_[iv] - pk.v.cross(nloc);
    if (record_node == nn_ - 1) {
      tip_force = R * nd_[nn_ - 1];
      tip_moment = R * md_[nn_ - 1];
    }
  }
  const Vec3 fa = R * a - f_known;  // (3.10): compensation of the known loads f_l + f_e
  const Vec3 la = R * b - l_known;
  f += fa;
  l += la;
  if (record_node >= 0) {
    f_a[record_node] = fa;
    l_a[record_node] = la;
  }
}

}  // namespace softarm
