#include "softarm/workspace.hpp"

namespace softarm {

Workspace::Workspace(const RodModel& model) {
  const int nn = model.n_nodes(), np = model.n_points();
  f_ext.assign(nn, Vec3::Zero());
  l_ext.assign(nn, Vec3::Zero());
  dim_scale.assign(nn, 1.0);
  actuators.resize(model.N());
  sec.resize(np);
  cache.resize(np);
  cur.resize(nn);
  trial.resize(nn);
  const int ns = 4 * model.N() + 1;
  const SlotValues zero{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  for (auto* a : {&slot_cur, &slot_trial, &slot_prev, &slot_rate}) a->assign(ns, zero);
  hist.assign(ns, SlotHistory{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
                              Vec3::Zero()});
}

}  // namespace softarm
