// The arc-length ODE (3.1), (3.2) with the constitutive law (3.8), integrated by classic RK4
// from the base (3.5) with guessed n(0), m(0) (3.6); returns the free-end residual (3.7).
#pragma once
#include <vector>

#include "softarm/workspace.hpp"

namespace softarm {

class ArcLength {
 public:
  ArcLength(const RodModel& model, Workspace& ws);

  // Characteristic force [N] and moment [N m] used to scale unknowns and residuals.
  double force_scale() const { return f_c_; }
  double moment_scale() const { return m_c_; }

  // x = (n(0)/F_c, m(0)/M_c). Writes node states into ws.trial and r = scaled tip residual.
  // Returns false if the integration produced a non-finite value.
  bool residual(const double* x, double* r);

  // Building blocks for multiple shooting: the base state (3.5)-(3.6) for scaled x; RK4 over
  // intervals [j0, j1) from y (in place, recording nodes j0 .. j1-1); the scaled tip residual
  // (3.7) from the state at s = L (records node N). Each returns false on a non-finite value.
  void base_state(const double* x, State& y) const;
  bool integrate(int j0, int j1, State& y);
  bool tip_residual(const State& y, double* r);
  // The right-hand side y_s = f(y) at node j (its own stage slot: 4 j, the tip slot for j = N),
  // for collocation in arc length; records the node's outputs in ws.trial when `record`.
  // `interval`: the interval (j - 1 or j) the rate serves (PointKinematics::interval), for
  // node terms whose loads differ between the two sides of a node; -1: not said.
  void node_rate(int j, const State& y, State& dy, bool record, int interval = -1) {
    rhs(j < model_.N() ? 4 * j : 4 * model_.N(), y, dy, record ? j : -1, interval);
  }

  // Scaled tip residuals of up to kMaxLanes guesses at once, integrated side by side (SIMD
  // across guesses), for difference Jacobians. x, r: 6 x lanes, column-major (one column per
  // guess). Node states are not recorded. Returns false if a lane produced a non-finite value.
#ifndef SOFTARM_LANES
#define SOFTARM_LANES 4
#endif
  static constexpr int kMaxLanes = SOFTARM_LANES;  // 4 (AVX2) or 8 (AVX-512), see CMakeLists.txt
  bool residual_lanes(const double* x, double* r, int lanes);
  // RK4 over intervals [j0, j1) from `lanes` start states at once (in place), as integrate()
  // but without recording nodes: the difference columns of multiple shooting and collocation.
  // stride 2 or 3: RK4 steps of that many intervals while they fit (then one of the two or one
  // intervals left), midpoint stages at the middle node's slot or the middle interval's
  // midpoint slot (1/2 or 1/3 of the work, a Jacobian accurate to about
  // (lambda stride ds)^5 / 120 relative).
  bool integrate_lanes(int j0, int j1, State* y, int lanes, int stride = 1);
  // Collocation's residual sweeps, with the segments [jb[i], jb[i+1]) integrated side by side,
  // kMaxLanes at a time (group g: segments g K .. g K + K - 1). begin_segment_sweeps() packs
  // this step's per-slot constants for every lane (once per solve, after the caches and
  // histories are set; allocates only when jb changes); integrate_segment_group(g, y)
  // integrates group g from its start states y (in place), keeping its recordings packed;
  // record_segment_sweep() writes what the last sweep recorded (node outputs, slot values)
  // into ws.trial, as integrate() records. Needs no node terms (they are called per point).
  void begin_segment_sweeps(const std::vector<int>& jb);
  bool integrate_segment_group(int g, State* y);
  void record_segment_sweep();
  // node_rate of `lanes` states at node j at once, without recording: the difference columns
  // of the trapezoidal rule in arc length.
  void node_rate_lanes(int j, const State* y, State* dy, int lanes, int interval = -1);

  // The staggered scheme in arc length (collocation.hpp, ArcLengthScheme::Staggered): the
  // strains and internal wrench at the midpoint of each interval, the kinematics (p, R, q, w)
  // and the momentum balance of a cell of length ds around each node (lumped mass).
  struct MidPoint {
    Mat3 R, half;        // R_i+1/2 = R_i half, half = cay(ds/2 u), R_i+1 = R_i half^2
    Vec3 ev, eu, v, u;   // strains (3.8) and their deviations from v*, u*
    Vec3 vt, ut;         // their time derivatives (3.3)
    Vec3 n, m, ps;       // global internal force and moment, p_s = R v
  };
  // Midpoint of interval i from node i's state y, whose n, m entries hold the midpoint's
  // internal force and moment in its own material frame (R_i+1/2^T n, R_i+1/2^T m).
  void staggered_mid(int i, const State& y, MidPoint& o) const;
  // The cell of node j (the tip's for j = N): n_s = F and m_s = G - p_s^ n of (3.1), (3.3),
  // (3.22) from y's R, q, w (per unit length).
  void staggered_node(int j, const State& y, Vec3& F, Vec3& G) const;
  // Derivatives of that cell's F and G with respect to its q and w (local frames): Fq, Fw,
  // Gw (G does not depend on q). For the analytic columns of the staggered Jacobian.
  void staggered_node_jacobian(int j, const State& y, Mat3& Fq, Mat3& Fw, Mat3& Gw) const;
  // Records node j's outputs (p, R, q, w of y; the node's internal force n and moment m, both
  // global; v, u from (3.8)) and its slots, or the midpoint values of interval i with the
  // interval's mean q, w (local frames) in its two stage slots.
  void record_staggered_node(int j, const State& y, const Vec3& n, const Vec3& m);
  void record_staggered_mid(int i, const MidPoint& o, const Vec3& q, const Vec3& w);

  const RodModel& model() const { return model_; }
  Workspace& workspace() { return ws_; }

  std::vector<NodeTerm*> terms;  // not owned

 private:
  // Right-hand side at RK4 slot `slot` (see Workspace); records the slot's trial values.
  void rhs(int slot, const State& y, State& dy, int record_node, int interval = -1);

  friend struct LaneIntegrator;
  const RodModel& model_;
  Workspace& ws_;
  double f_c_, m_c_;
  // begin_segment_sweeps(): the grouping, the longest segment, packed constants and recordings.
  std::vector<int> seg_jb_;
  int seg_len_ = 0;
  std::vector<double> seg_const_, seg_slot_rec_, seg_node_rec_;
};

}  // namespace softarm
