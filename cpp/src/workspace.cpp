#include "softarm/workspace.hpp"

namespace softarm {

Workspace::Workspace(const RodModel& model) {
  const int nn = model.n_nodes(), np = model.n_points();
  f_ext.assign(nn, Vec3::Zero());
  l_ext.assign(nn, Vec3::Zero());
  dim_scale.assign(nn, 1.0);
  sec.resize(np);
  cache.resize(np);
  cur.resize(nn);
  trial.resize(nn);
  for (auto* a : {&vt, &ut, &qt, &wt, &ev_prev, &eu_prev, &q_prev, &w_prev, &hv, &hu, &qh, &wh})
    a->assign(nn, Vec3::Zero());
}

}  // namespace softarm
