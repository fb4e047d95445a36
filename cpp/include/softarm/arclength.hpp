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

  std::vector<NodeTerm*> terms;  // not owned

 private:
  void rhs(int k, const State& y, State& dy, int record_node);

  const RodModel& model_;
  Workspace& ws_;
  double f_c_, m_c_;
};

}  // namespace softarm
