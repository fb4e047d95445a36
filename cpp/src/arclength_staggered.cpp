// The staggered scheme in arc length (ArcLengthScheme::Staggered, collocation.hpp): the
// evaluations at the interval midpoints and at the nodes' cells. As in discrete elastic rods
// (and PyElastica), internal wrenches and strains live between the nodes, so a wave at the grid
// scale has a finite frequency (2 c / ds) instead of the infinite one of the node-collocated
// trapezoidal rule, which the trapezoidal rule in time maps onto its undamped period-2 mode.
#include <cmath>

#include "softarm/arclength.hpp"
#include "so3.hpp"

namespace softarm {

void ArcLength::staggered_mid(int i, const State& y, MidPoint& o) const {
  const int slot = 4 * i + 1;
  const PointCache& c = ws_.cache[2 * i + 1];
  const SlotHistory& h = ws_.hist[slot];
  const Eigen::Map<const Mat3> Ri(y.data() + 3);
  const Eigen::Map<const Vec3> nl(y.data() + 12), ml(y.data() + 15);
  Vec3 nb = nl, mb = ml;
  if (ws_.actuators.active) {  // the backbone's share of the section's wrench (actuators.hpp)
    nb -= ws_.load_scale * ws_.actuators.n_local[slot];
    mb -= ws_.load_scale * ws_.actuators.m_local[slot];
  }
  o.ev = c.minv_se.cwiseProduct(nb) + h.cv;  // (3.8)
  o.eu = c.minv_bt.cwiseProduct(mb) + h.cu;
  o.v = c.vstar + o.ev;
  o.u = c.ustar + o.eu;
  o.vt = ws_.c0 * o.ev + h.hv;  // (3.3)
  o.ut = ws_.c0 * o.eu + h.hu;
  // (3.2) R_s = R u^ over half an interval; R_i+1 = R_i half^2 (the Cayley map: symmetric,
  // second order, no trigonometric functions).
  o.half = so3::cay(0.5 * model_.ds() * o.u);
  o.R.noalias() = Ri * o.half;
  o.ps.noalias() = o.R * o.v;  // (3.2) p_s = R v
  o.n.noalias() = o.R * nl;
  o.m.noalias() = o.R * ml;
}

void ArcLength::staggered_node(int j, const State& y, Vec3& F, Vec3& G) const {
  const int slot = ws_.node_slot(j);
  const PointCache& c = ws_.cache[2 * j];
  const SlotHistory& h = ws_.hist[slot];
  const Eigen::Map<const Mat3> R(y.data() + 3);
  const Eigen::Map<const Vec3> q(y.data() + 18), w(y.data() + 21);
  const double c0 = ws_.c0, lam = ws_.load_scale;
  const Vec3 qt = c0 * q + h.qh, wt = c0 * w + h.wh;  // (3.3)
  Vec3 f = lam * c.f_body;                             // (3.4), (3.22)
  if (c0 != 0.0 && ws_.has_drag) f.noalias() -= R * (ws_.env.drag * q.cwiseProduct(q.cwiseAbs()));
  // (3.1) n_s = R rho A (w^ q + q_t) - f,  m_s = R rho (w^ J w + J w_t) - p_s^ n - l
  F.noalias() = R * (c.rho_a * (w.cross(q) + qt)) - f;
  const Vec3 jw = c.rho_j.cwiseProduct(w);
  G.noalias() = R * (w.cross(jw) + c.rho_j.cwiseProduct(wt)) - lam * c.l_body;
}

void ArcLength::staggered_node_jacobian(int j, const State& y, Mat3& Fq, Mat3& Fw, Mat3& Gw) const {
  const PointCache& c = ws_.cache[2 * j];
  const Eigen::Map<const Mat3> R(y.data() + 3);
  const Eigen::Map<const Vec3> q(y.data() + 18), w(y.data() + 21);
  const double c0 = ws_.c0;
  // d/dq of rho A (w^ q + c0 q), and of the drag's R D (q |q|) (componentwise |q|): D diag(2 |q|).
  Mat3 dq = c.rho_a * (hat(w) + c0 * Mat3::Identity());
  if (c0 != 0.0 && ws_.has_drag) dq.noalias() += ws_.env.drag * (2.0 * q.cwiseAbs()).asDiagonal();
  Fq.noalias() = R * dq;
  Fw.noalias() = -c.rho_a * R * hat(q);  // w^ q = -q^ w
  // d/dw of w^ J w + c0 J w: w^ J - (J w)^ + c0 J.
  const Vec3 jw = c.rho_j.cwiseProduct(w);
  const Mat3 J = c.rho_j.asDiagonal();
  Gw.noalias() = R * (hat(w) * J - hat(jw) + c0 * J);
}

void ArcLength::record_staggered_node(int j, const State& y, const Vec3& n, const Vec3& m) {
  const int slot = ws_.node_slot(j);
  const PointCache& c = ws_.cache[2 * j];
  const SlotHistory& h = ws_.hist[slot];
  const Eigen::Map<const Mat3> R(y.data() + 3);
  const Eigen::Map<const Vec3> q(y.data() + 18), w(y.data() + 21);
  Vec3 nb = R.transpose() * n, mb = R.transpose() * m;
  if (ws_.actuators.active) {
    nb -= ws_.load_scale * ws_.actuators.n_local[slot];
    mb -= ws_.load_scale * ws_.actuators.m_local[slot];
  }
  const Vec3 ev = c.minv_se.cwiseProduct(nb) + h.cv, eu = c.minv_bt.cwiseProduct(mb) + h.cu;
  NodeStates& s = ws_.trial;
  s.p[j] = y.segment<3>(0);
  s.R[j] = R;
  s.n[j] = n;
  s.m[j] = m;
  s.v[j] = c.vstar + ev;
  s.u[j] = c.ustar + eu;
  s.q[j] = q;
  s.w[j] = w;
  // The node's own slot, and the end slot of the interval before (4 j - 1), which the RK4
  // scheme would evaluate there: a later switch of scheme finds sound histories.
  ws_.slot_trial[slot] = SlotValues{ev, eu, q, w};
  if (j > 0) ws_.slot_trial[4 * j - 1] = ws_.slot_trial[slot];
}

void ArcLength::record_staggered_mid(int i, const MidPoint& o, const Vec3& q, const Vec3& w) {
  ws_.slot_trial[4 * i + 1] = SlotValues{o.ev, o.eu, q, w};
  ws_.slot_trial[4 * i + 2] = ws_.slot_trial[4 * i + 1];
}

}  // namespace softarm
