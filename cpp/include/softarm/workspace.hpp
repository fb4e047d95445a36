// Mutable data of a simulation: state history, per-point caches, node outputs.
// Allocated once at construction; a time step only reads and writes these buffers.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

#include "softarm/actuators.hpp"
#include "softarm/loads.hpp"
#include "softarm/rod_model.hpp"
#include "softarm/warm_start.hpp"

namespace softarm {

// Time history at one RK4 stage "slot". Every place where the arc-length right-hand side is
// evaluated (4 stages per interval, plus the tip) keeps its own history, so the BDF formula
// (3.3) always differences values of the same point: interpolating nodal histories to the
// midpoints instead is inconsistent and was measured to pump energy into the rod.
struct SlotHistory {
  // (3.8) in deviation form: v - v* = (K + c0 B)^-1 [R^T n - B (c0 v* + v_h)]; cv, cu are its
  // constant parts and hv = c0 v* + v_h, hu = c0 u* + u_h, so that v_t = c0 (v - v*) + hv.
  Vec3 cv, cu, hv, hu;
  Vec3 qh, wh;  // history terms of (3.3) for q, w
};

// ev = v - v*, eu = u - u* are kept instead of v, u: the axial strain of a stiff rod is ~1e-7,
// which v itself (about 1) cannot resolve to the precision the time derivatives need.
struct SlotValues {  // ev, eu, q, w at one slot
  Vec3 ev, eu, q, w;
};

// Node-wise state of the rod at one time (arrays of N + 1 entries).
struct NodeStates {
  std::vector<Vec3> p, n, m, v, u, q, w;
  std::vector<Mat3> R;
  void resize(int nn) {
    for (auto* a : {&p, &n, &m, &v, &u, &q, &w}) a->assign(nn, Vec3::Zero());
    R.assign(nn, Mat3::Identity());
  }
};

// Per-point quantities that are constant during one step's boundary-value solve.
struct PointCache {
  Vec3 minv_se, minv_bt;   // diag (K + c0 B)^-1 of (3.8)
  Vec3 vstar, ustar;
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
  ActuatorLoads actuators;         // segment-spanning actuators, per slot (actuators.hpp)

  // Sections and caches at the 2N + 1 evaluation points.
  std::vector<SectionProps> sec;
  std::vector<PointCache> cache;

  // Committed node state at step i (outputs) and the trial state of the solve in progress.
  NodeStates cur, trial;
  // Slot states: 4 per interval (slot 4j = node j, 4j+1 and 4j+2 the midpoint stages, 4j+3 the
  // end of the interval) and slot 4N at the tip. Committed (step i), trial, step i - 1, and the
  // time derivatives at step i.
  std::vector<SlotValues> slot_cur, slot_trial, slot_prev, slot_rate;
  std::vector<SlotHistory> hist;  // histories of the step being solved
  // The slot holding node j's own values (the first stage of interval j; the tip slot for j = N).
  int node_slot(int j) const { return std::min(4 * j, static_cast<int>(hist.size()) - 1); }
  static int point_of_slot(int slot) { return slot / 4 * 2 + (slot % 4 == 0 ? 0 : slot % 4 == 3 ? 2 : 1); }

  // Base unknowns (n(0), m(0)) of the last solutions and the next step's guess.
  WarmStart warm_start;
  bool sections_dirty = true;
  long sections_version = 0;  // incremented whenever sec[] is recomputed
  double c0_last_solve = 0.0;
  bool has_drag = false;  // env.drag != 0, refreshed per step
  // c0 and sections_version the section-dependent part of `cache` was computed for.
  double cache_c0 = NAN;
  long cache_sections_version = -1;
};

}  // namespace softarm
