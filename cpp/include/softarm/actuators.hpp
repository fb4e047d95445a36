// Segment-spanning actuators as internal loads of the cross-sections they span
// (shared/DESIGN.md 2.1 and E13; docs/one_loop.md has the derivation).
//
// An actuator is k parallel elements at offsets r_i = (x_i, y_i, 0) from the backbone, in the
// local cross-section plane, over the arc length [s0, s1]. Element i carries an axial force
// T_i [N] along the section normal R e3 (T > 0 pulls: a tendon or a contractile voxel;
// T = -p A < 0 pushes: a pressurized chamber). The state n, m of the arc-length ODE is the
// section's total internal wrench (backbone plus elements), so the balance laws (3.1) are
// unchanged and the actuators enter only through the constitutive law (3.8): the elastic
// backbone carries R^T n - sum_i T_i e3 and R^T m - sum_i T_i r_i x e3 (local frame). With the
// total wrench as the state, n and m stay continuous at the span ends; this is the same model
// as a point wrench at each end of the span plus the distributed loads d/ds of the elements'
// wrench, which the backbone's curvature and strain produce (Till et al. 2019), not (3.35)'s
// p A added to a load per unit length (E13) with its moment about the origin (E7).
//
// The loads are kept per RK4 slot (Workspace): a span that ends on node j acts on the last
// slot of interval j - 1 but not on the first slot of interval j, so the jump of the elastic
// wrench at a span end falls between intervals and RK4 keeps its order on either side.
#pragma once
#include <vector>

#include "softarm/types.hpp"

namespace softarm {

class RodModel;

class ActuatorLoads {
 public:
  // Sized for a rod of N intervals (4 N + 1 slots).
  void resize(int n_intervals);

  // Register an actuator over [s0, s1] [m] (both on nodes: s = j L / N within 1e-9 L) with
  // element offsets (x, y) [m] (k >= 1, finite). Returns its index. Allocates (set-up only).
  int add(const RodModel& model, double s0, double s1, const std::vector<Eigen::Vector2d>& offsets);

  // Signed element forces T (k entries) [N] of actuator `index`; changeable between steps,
  // allocation-free. Throws InvalidArgument on a wrong count or a non-finite value.
  void set_tensions(int index, const double* T, int k);

  int size() const { return static_cast<int>(acts_.size()); }
  int elements(int index) const { return static_cast<int>(acts_.at(index).offsets.size()); }
  // Resultant element wrench of actuator `index` in the local frame: sum T e3, sum T r x e3.
  void resultant(int index, Vec3& force, Vec3& moment) const;

  // Per slot, the elements' share of the section's internal wrench, local frame (R^T n_act,
  // R^T m_act); zero outside every span. `active` is false while all are zero.
  std::vector<Vec3> n_local, m_local;
  bool active = false;

 private:
  struct Span {
    int slot_begin, slot_end;  // slots [slot_begin, slot_end) and, when at_tip, the tip slot
    bool at_tip;
    std::vector<Eigen::Vector2d> offsets;
    Vec3 force = Vec3::Zero(), moment = Vec3::Zero();
  };
  void refresh();
  std::vector<Span> acts_;
  int n_intervals_ = 0;
};

}  // namespace softarm
