#include "softarm/convergence_advice.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace softarm {

void shooting_amplification(const FailureCase& fc, double& kl_bending, double& kl_shear) {
  const double c0 = fc.ws.c0, L = fc.model.spec().length, rho = fc.model.spec().rho;
  const SectionProps s = fc.model.section(0);
  // Damping stiffens the step's constitutive law to K + c0 B (3.8); with B = tau K that is
  // K (1 + c0 tau). With explicit damping diagonals use their ratio to K instead.
  const double ei = std::min(s.k_bt.x(), s.k_bt.y()), ga = std::min(s.k_se.x(), s.k_se.y());
  const double ei_eff = ei + c0 * std::min(s.b_bt.x(), s.b_bt.y());
  const double ga_eff = ga + c0 * std::min(s.b_se.x(), s.b_se.y());
  kl_bending = L * std::pow(rho * s.area * c0 * c0 / ei_eff, 0.25);
  kl_shear = L * c0 * std::sqrt(rho * s.area / ga_eff);
}

std::string convergence_advice(const FailureCase& fc) {
  std::ostringstream a;
  a.precision(3);
  const bool overflow = !std::isfinite(fc.report.residual) || fc.report.residual >= 1e29;
  if (fc.ws.c0 == 0.0) {
    a << "A static solve from a distant guess can fail or find another equilibrium: "
         "Simulator.solve_static() continues the load in adaptive steps from the unloaded rod";
    if (fc.solver == "shooting") a << "; solver='auto' adds multiple shooting where single shooting fails";
    return a.str();
  }
  double kb, ks;
  shooting_amplification(fc, kb, ks);
  const double kl = std::max(kb, ks);
  if (overflow) a << "The arc-length integration overflowed. ";
  a << "Shooting amplifies errors of the base unknowns about like exp(k L); at dt = " << fc.dt
    << " s (c0 = " << fc.ws.c0 << " 1/s) k L is about " << kb << " for bending and " << ks
    << " for shear";
  // Segments of the failed solve, from its report (single shooting: 1; collocation: M, or N
  // with the trapezoidal rule); the option as a fallback for a report without them.
  const int N = fc.model.N();
  const int m_now = fc.report.segments > 0 ? fc.report.segments
                    : fc.solver == "shooting" ? 1
                    : fc.segments > 0        ? fc.segments
                                             : std::clamp(N / 5, 2, 8);
  const int m_need = std::min(N, static_cast<int>(std::ceil(kl / 3.0)));
  // How sharply the last committed shape bends per interval: a bend of about a radian within
  // one interval is beyond what the grid resolves, whatever the solver.
  const double ds = fc.model.ds();
  double bend = 0;
  int at = 0;
  for (int j = 0; j < static_cast<int>(fc.ws.cur.u.size()); ++j) {
    const double b = std::hypot(fc.ws.cur.u[j].x(), fc.ws.cur.u[j].y()) * ds;
    if (b > bend) bend = b, at = j;
  }
  const bool nodal = fc.report.trapezoidal || fc.report.staggered;  // every node's unknowns
  if (nodal) {
    a << "; this solve used the " << (fc.report.staggered ? "staggered scheme" : "trapezoidal rule")
      << " in arc length over all " << N
      << " intervals (k ds about " << kl / N << "), so more segments cannot help: the Newton "
         "iteration did not converge from the step's prediction";
  } else if (kl / m_now > 3.0 && m_now < m_need) {
    if (fc.solver == "shooting")
      a << "; solver='auto' or 'multiple_shooting' with segments=" << m_need
        << " cuts the rod so each segment sees about exp(k L / M) = exp(3)";
    else
      a << "; this solve had " << m_now << " segments (exp(k L / M) = exp(" << kl / m_now
        << ") each): segments=" << m_need << " gives about exp(3)";
    a << ". A smaller dt raises k L (like dt^-1/2 for bending, dt^-1 for shear); material "
         "damping (tau) lowers it";
  } else {
    a << "; with " << m_now << " segment(s) each sees about exp(" << kl / m_now << ")";
    if (m_now >= N)
      a << " and more segments than intervals are not possible";
    else
      a << ", a moderate amplification";
    a << ": the Newton iteration did not converge from the step's prediction";
  }
  if (bend > 0.5)
    a << ". The last committed shape bends by " << bend << " rad within one interval (node " << at
      << "): the grid does not resolve that bend; more nodes (N) do";
  if (nodal || !(kl / m_now > 3.0 && m_now < m_need))
    a << ". Abrupt load changes can be ramped over several steps, material damping (tau) smooths "
         "the step, and a smaller dt shortens it (though it raises k L)";
  return a.str();
}

}  // namespace softarm
