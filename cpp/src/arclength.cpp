#include "softarm/arclength.hpp"

#include <cmath>

namespace softarm {

ArcLength::ArcLength(const RodModel& model, Workspace& ws) : model_(model), ws_(ws) {
  const SectionProps s0 = model.section(0);
  const double ei = std::max(s0.k_bt.x(), s0.k_bt.y());
  const double L = model.spec().length;
  f_c_ = ei / (L * L);
  m_c_ = ei / L;
}

void ArcLength::rhs(int slot, const State& y, State& dy, int record_node, int interval) {
  const int k = Workspace::point_of_slot(slot);
  const PointCache& c = ws_.cache[k];
  const SlotHistory& h = ws_.hist[slot];
  const Eigen::Map<const Vec3> p(y.data());
  const Eigen::Map<const Mat3> R(y.data() + 3);
  const Eigen::Map<const Vec3> n(y.data() + 12), m(y.data() + 15), q(y.data() + 18),
      w(y.data() + 21);

  // (3.8): v, u from the internal force and moment (diagonal K, B), in deviation form. The
  // backbone carries the section's wrench less the actuator elements' share (actuators.hpp).
  Vec3 nb = R.transpose() * n, mb = R.transpose() * m;
  if (ws_.actuators.active) {
    nb -= ws_.load_scale * ws_.actuators.n_local[slot];
    mb -= ws_.load_scale * ws_.actuators.m_local[slot];
  }
  const Vec3 ev = c.minv_se.cwiseProduct(nb) + h.cv;
  const Vec3 eu = c.minv_bt.cwiseProduct(mb) + h.cu;
  const Vec3 v = c.vstar + ev, u = c.ustar + eu;
  // (3.3): time derivatives by the BDF formula.
  const double c0 = ws_.c0;
  const Vec3 vt = c0 * ev + h.hv, ut = c0 * eu + h.hu, qt = c0 * q + h.qh, wt = c0 * w + h.wh;
  ws_.slot_trial[slot] = SlotValues{ev, eu, q, w};

  const Vec3 ps = R * v;
  Eigen::Map<Vec3>(dy.data()) = ps;                       // (3.2) p_s = R v
  // (3.2) R_s = R u^, column by column.
  Eigen::Map<Mat3> Rs(dy.data() + 3);
  Rs.col(0) = u.z() * R.col(1) - u.y() * R.col(2);
  Rs.col(1) = u.x() * R.col(2) - u.z() * R.col(0);
  Rs.col(2) = u.y() * R.col(0) - u.x() * R.col(1);

  // (3.4), (3.22): f = f_l + f_e (environment, caller arrays), then per-node terms.
  const double lam = ws_.load_scale;
  Vec3 f, l;
  auto known_loads = [&]() {
    f = lam * c.f_body;
    l = lam * c.l_body;
    if (c0 != 0.0 && ws_.has_drag) f.noalias() -= R * (ws_.env.drag * q.cwiseProduct(q.cwiseAbs()));
  };
  bool wrench_set = false;
  if (!terms.empty()) {
    const Mat3 Rm = R;
    const Vec3 pm = p, qv = q, wv = w;
    const PointKinematics pk{k, 0.5 * k * model_.ds(), ws_.t, &Rm, &pm, v, u, qv, wv, vt, ut, qt, wt, interval};
    Vec3 ns, ms;
    if (terms.size() == 1 && terms[0]->wrench_derivative(pk, record_node, ns, ms)) {
      wrench_set = true;
      Eigen::Map<Vec3>(dy.data() + 12) = ns;
      Eigen::Map<Vec3>(dy.data() + 15) = ms;
      if (record_node >= 0) {  // let the term record its loads at the node
        known_loads();
        const Vec3 f_known = f, l_known = l;
        terms[0]->add(pk, f_known, l_known, record_node, f, l);
      }
    } else {
      known_loads();
      const Vec3 f_known = f, l_known = l;
      for (NodeTerm* term : terms) term->add(pk, f_known, l_known, record_node, f, l);
    }
  } else {
    known_loads();
  }
  if (!wrench_set) {
    // (3.1) n_s = R rho A (w^ q + q_t) - f,  m_s = R rho (w^ J w + J w_t) - p_s^ n - l
    Eigen::Map<Vec3>(dy.data() + 12) = R * (c.rho_a * (w.cross(q) + qt)) - f;
    const Vec3 jw = c.rho_j.cwiseProduct(w);
    Eigen::Map<Vec3>(dy.data() + 15) = R * (w.cross(jw) + c.rho_j.cwiseProduct(wt)) - ps.cross(n) - l;
  }
  Eigen::Map<Vec3>(dy.data() + 18) = vt - u.cross(q) + w.cross(v);  // (3.2) q_s
  Eigen::Map<Vec3>(dy.data() + 21) = ut - u.cross(w);               // (3.2) w_s

  if (record_node >= 0) {
    NodeStates& s = ws_.trial;
    s.p[record_node] = p;
    s.R[record_node] = R;
    s.n[record_node] = n;
    s.m[record_node] = m;
    s.v[record_node] = v;
    s.u[record_node] = u;
    s.q[record_node] = q;
    s.w[record_node] = w;
  }
}

void ArcLength::base_state(const double* x, State& y) const {
  const RodSpec& spec = model_.spec();
  Eigen::Map<Vec3>(y.data()) = spec.p0;  // (3.5)
  Eigen::Map<Mat3>(y.data() + 3) = spec.R0;
  Eigen::Map<Vec3>(y.data() + 12) = f_c_ * Eigen::Map<const Vec3>(x);  // (3.6)
  Eigen::Map<Vec3>(y.data() + 15) = m_c_ * Eigen::Map<const Vec3>(x + 3);
  y.tail<6>().setZero();  // q(0) = w(0) = 0 (3.5)
}

bool ArcLength::integrate(int j0, int j1, State& y) {
  const double h = model_.ds();
  State k1, k2, k3, k4, tmp;
  for (int j = j0; j < j1; ++j) {  // classic RK4 over the nodes; stages at s_j, s_j + h/2, s_j+1
    rhs(4 * j, y, k1, j);
    tmp = y + 0.5 * h * k1;
    rhs(4 * j + 1, tmp, k2, -1);
    tmp = y + 0.5 * h * k2;
    rhs(4 * j + 2, tmp, k3, -1);
    tmp = y + h * k3;
    rhs(4 * j + 3, tmp, k4, -1);
    y += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return y.allFinite();
}

bool ArcLength::tip_residual(const State& y, double* r) {
  const int N = model_.N();
  State dy;
  rhs(4 * N, y, dy, N);  // tip values of v, u for the outputs
  if (!y.allFinite()) {
    for (int i = 0; i < 6; ++i) r[i] = 1e30;
    return false;
  }
  const Eigen::Map<const Mat3> R(y.data() + 3);
  const Eigen::Map<const Vec3> nL(y.data() + 12), mL(y.data() + 15), qL(y.data() + 18),
      wL(y.data() + 21);
  const double lam = ws_.load_scale;
  Vec3 f_tip = lam * ws_.tip.force;
  if (ws_.tip.mass > 0) {
    const Vec3 qt = ws_.c0 * qL + ws_.hist[4 * N].qh;
    f_tip += ws_.tip.mass * (lam * ws_.env.gravity - R * (wL.cross(qL) + qt));
  }
  // (3.7) with an applied tip load: n(L) = F_tip, m(L) = M_tip.
  Eigen::Map<Vec3> rn(r), rm(r + 3);
  rn = (nL - f_tip - R * ws_.tip.follower_force) / f_c_;
  rm = (mL - lam * ws_.tip.moment - R * ws_.tip.follower_moment) / m_c_;
  return true;
}

bool ArcLength::residual(const double* x, double* r) {
  State y;
  base_state(x, y);
  const bool ok = integrate(0, model_.N(), y);
  return tip_residual(y, r) && ok;
}

}  // namespace softarm
