// Mutable data of a simulation: state history, per-point caches, node outputs.
// Allocated once at construction; a time step only reads and writes these buffers.
#pragma once
#include <vector>

#include "softarm/loads.hpp"
#include "softarm/rod_model.hpp"

namespace softarm {

// Node-wise state of the rod at one time (arrays of N + 1 entries).
// ev = v - v*, eu = u - u* are kept separately: the axial strain of a stiff rod is ~1e-7, which
// v itself (about 1) cannot resolve to the precision the time derivatives need.
struct NodeStates {
  std::vector<Vec3> p, n, m, v, u, q, w, ev, eu;
  std::vector<Mat3> R;
  void resize(int nn) {
    for (auto* a : {&p, &n, &m, &v, &u, &q, &w, &ev, &eu}) a->assign(nn, Vec3::Zero());
    R.assign(nn, Mat3::Identity());
  }
};

// Per-point quantities that are constant during one step's boundary-value solve.
struct PointCache {
  Vec3 minv_se, minv_bt;   // diag (K + c0 B)^-1 of (3.8)
  // (3.8) in deviation form: v - v* = (K + c0 B)^-1 [R^T n - B (c0 v* + v_h)]; cv, cu are the
  // constant parts and hv = c0 v* + v_h, hu = c0 u* + u_h, so that v_t = c0 (v - v*) + hv.
  Vec3 cv, cu, hv, hu;
  Vec3 vstar, ustar;
  Vec3 qh, wh;             // BDF history terms of (3.3) for q, w
  double rho_a;            // rho A [kg/m]
  Vec3 rho_j;              // rho diag(J) [kg m]
  Vec3 f_body;             // (rho - rho_w) A g + external force [N/m], global
  Vec3 l_body;             // external moment [N m/m], global
};

struct Workspace {
  explicit Workspace(const RodModel& model);

  // Time stepping.
  double t = 0.0;
  long steps_since_rest = 0;
  double c0 = 0.0, c1 = 0.0, c2 = 0.0, d1 = 0.0;  // BDF-alpha coefficients of this step
  double load_scale = 1.0;                         // continuation factor for static solves

  // Loads the caller may change between steps.
  Environment env;
  TipLoad tip;
  std::vector<Vec3> f_ext, l_ext;  // per node, global frame, per unit length [N/m], [N m/m]
  std::vector<double> dim_scale;   // per node section scale (area changes as dim_scale^2)

  // Sections and caches at the 2N + 1 evaluation points.
  std::vector<SectionProps> sec;
  std::vector<PointCache> cache;

  // Committed state at step i, its time derivatives, and the state at step i - 1.
  NodeStates cur, trial;
  std::vector<Vec3> vt, ut, qt, wt;
  std::vector<Vec3> ev_prev, eu_prev, q_prev, w_prev;
  // Node histories of the step being solved (hv = c0 v* + v_h, hu = c0 u* + u_h, q_h, w_h).
  std::vector<Vec3> hv, hu, qh, wh;

  // Base unknowns (n(0), m(0)) of the last two solutions, for warm starts.
  Eigen::Matrix<double, 6, 1> x_last = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> x_prev = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> x_prev2 = Eigen::Matrix<double, 6, 1>::Zero();
  bool sections_dirty = true;
  bool use_extrapolation = false;  // warm-start predictor choice, see Simulator::step
  double c0_last_solve = 0.0;
  bool has_drag = false;  // env.drag != 0, refreshed per step
};

}  // namespace softarm
