// Decentralized inverse-dynamics configuration tracking (Section 3.1.2, (3.10)-(3.21), Alg. 4).
//
// One NodeTerm evaluated at every RK4 stage of the arc-length integration. Two realizations:
//
//  * TrackingLaw::Literal -- (3.10) exactly as printed: the bracket
//      K_m1 vbar_tt + K_v1 (vbar_t - v_t) + K_p1 (vbar - v)
//    is applied as a distributed force (and likewise the moment), minus the known loads.
//
//  * TrackingLaw::InverseDynamics -- the closed loop (3.17) enforced through the rod model:
//    per node the commanded strains v^d, u^d solve the BDF-discretized (3.17)
//      K_m1 (vbar_tt - v_tt) + K_v1 (vbar_t - v_t) + K_p1 (vbar - v) = 0
//    for the new step, and the actuator loads are those that make the internal wrench equal
//    the wrench of (3.8) at v^d, u^d: with N^d = K_se (v^d - v*) + B_se v^d_t (local frame),
//      f = R rho A (w^ q + q_t) - R (u^ N^d + N^d_s),                         from (3.1)
//      l = R rho (w^ J w + J w_t) - p_s^ n - R (u^ M^d + M^d_s),
//    plus the tip wrench n(L) = R N^d(L), m(L) = R M^d(L) (a follower load of the distal
//    actuator). The tracking error then obeys the BDF-discretized (3.18) node by node.
//
// Gains (3.11) are evaluated from each point's current section (decentralized):
//   K_m1 = rho A, K_m2 = rho diag(J), K_v1 = v1 B_se, K_p1 = p1 K_se, K_v2 = v2 B_bt,
//   K_p2 = p2 K_bt.
// All per-node arrays have N + 1 entries; midpoint values are averages of the two nodes.
#pragma once
#include <vector>

#include "softarm/stepper.hpp"

namespace softarm {

enum class TrackingLaw { Literal, InverseDynamics };
enum class Feedforward { Analytic, Bdf };

// Reference configuration at the nodes for the step being solved (local frame).
struct TrackingReference {
  std::vector<Vec3> v, v_t, v_tt;  // vbar [-], [1/s], [1/s^2]
  std::vector<Vec3> u, u_t, u_tt;  // ubar [1/m], [1/(m s)], [1/(m s^2)]
  void resize(int nn);
};

class TrackingController : public NodeTerm {
 public:
  // The simulator must outlive the controller; the controller registers itself with add_term.
  // One controller per simulator: it owns the follower tip wrench (TipLoad::follower_*) and the
  // shooting warm start (Workspace::warm_start) of the inverse-dynamics law.
  TrackingController(Simulator& sim, TrackingLaw law = TrackingLaw::InverseDynamics,
                     Feedforward ff = Feedforward::Bdf);

  // --- inputs the caller may change between steps -------------------------------------
  TrackingReference& reference() { return ref_; }  // fill before each step
  // Per-node gain coefficients of (3.11) (default 1) and the actuation mask (1 on, 0 off).
  std::vector<double> v1, p1, v2, p2, active;
  TrackingLaw law;
  // vbar_t, vbar_tt used by the law: the reference's own (Analytic) or the BDF (3.3) of the
  // reference samples (Bdf, consistent with the time discretization).
  Feedforward feedforward;

  // Prepare for a static solve at the current reference (c0 = 0: v^d = vbar, u^d = ubar).
  void prepare_static();

  // --- NodeTerm -------------------------------------------------------------------------
  void begin_step(double t, double c0) override;
  void add(const PointKinematics& k, const Vec3& f_known, const Vec3& l_known, int record_node,
           Vec3& f, Vec3& l) override;
  // InverseDynamics fast path: with the loads of add(), (3.1) reduces to
  // n_s = R (u^ N^d + N^d_s), m_s = R (u^ M^d + M^d_s); evaluated directly.
  bool wrench_derivative(const PointKinematics& k, int record_node, Vec3& n_s, Vec3& m_s) override;
  // InverseDynamics with every node's actuation on (a failed node is the passive rod there).
  bool prescribes_wrench() const override;

  // --- outputs of the last solve, per node ---------------------------------------------
  std::vector<Vec3> f_a, l_a;           // applied actuator force [N/m] and moment [N m/m], global
  Vec3 tip_force = Vec3::Zero();        // distal actuator's tip force [N], global (InverseDynamics)
  Vec3 tip_moment = Vec3::Zero();       // and moment [N m]
  std::vector<Vec3> v_cmd, u_cmd;       // commanded strains v^d, u^d of the last step (InverseDynamics)

  // Closed-loop coefficients of (3.19) at node j: K'_v = K_v / K_m, K'_p = K_p / K_m
  // (first three entries strains v, last three curvatures u).
  void closed_loop_gains(int j, double* kv6, double* kp6) const;
  // Gains (3.11) at evaluation point k (diagonals): km1, kv1, kp1, km2, kv2, kp2.
  void gains_at(int k, Vec3& km1, Vec3& kv1, Vec3& kp1, Vec3& km2, Vec3& kv2, Vec3& kp2) const;

 private:
  double coef(const std::vector<double>& a, int k) const;
  void compute_targets(bool dynamic);
  void shift_history();
  void predict_base(const Vec3& nd0, const Vec3& md0);
  void ensure_targets();
  int interval_of(const PointKinematics& pk, int record_node) const;

  Simulator& sim_;
  const RodModel& model_;
  Workspace& ws_;
  int nn_;
  TrackingReference ref_;
  // Histories for the BDF of v_t (to form v_tt) and of the reference samples.
  std::vector<Vec3> vt1_, vt2_, vtt1_, ut1_, ut2_, utt1_;
  std::vector<Vec3> rv1_, rv2_, rvt1_, rvt2_, rvtt1_, ru1_, ru2_, rut1_, rut2_, rutt1_;
  // Values of the step being solved (become history when it is committed).
  std::vector<Vec3> rv0_, rvt0_, rvtt0_, ru0_, rut0_, rutt0_, hvt0_, hut0_;
  double c0_pending_ = 0.0;
  std::vector<Vec3> nd_, md_;  // N^d, M^d at the nodes, local frame
  // Everything add() needs at one evaluation point, packed (filled once per step).
  struct PointData {
    Vec3 nd, md;            // N^d, M^d (linear between nodes), local frame
    Vec3 k_se, b_se, vstar; // (3.8) to recover R^T n from v, v_t
    Vec3 rho_j;             // rho diag(J)
    double rho_a;           // rho A
    bool on;                // actuated
  };
  std::vector<PointData> pt_;
  std::vector<Vec3> sl_n_, sl_m_;  // N^d_s, M^d_s per interval
  // (3.17) solved for the commanded strain deviation, per node: x = a (.) (vbar_tt - ...) +
  // b (.) (vbar_t - v_h) + p (.) (vbar - v*), the gains (3.11) divided by K_m c0^2 + K_v c0 + K_p.
  // Depends on c0, the sections and the gain coefficients only: refreshed when one changes.
  struct NodeLaw {
    Vec3 a_v, b_v, p_v, a_u, b_u, p_u;
    Vec3 k_se, b_se, k_bt, b_bt, vstar, ustar;
  };
  std::vector<NodeLaw> node_law_;
  double node_law_c0_ = -1.0;
  long node_law_sections_ = -1;
  std::vector<double> node_law_v1_, node_law_p1_, node_law_v2_, node_law_p2_;  // made with these
  void refresh_node_law(double c0);
  long seen_steps_ = -1;
  long sections_seen_ = -1;  // Workspace::sections_version of the section data in pt_
  bool have_pending_ = false;
  bool static_mode_ = false;
  bool targets_ready_ = false;
};

}  // namespace softarm
