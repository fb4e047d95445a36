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
  if (kl > 8.0) {
    const int m = std::min(fc.model.N(), static_cast<int>(std::ceil(kl / 3.0)));
    if (fc.solver == "shooting")
      a << "; solver='auto' or 'multiple_shooting' cuts the rod into M segments (about exp(k L / M) each)";
    else
      a << "; more segments shorten each shooting interval (segments=" << m
        << " gives about exp(k L / M) = exp(3) per segment)";
    a << ". A smaller dt raises k L (like dt^-1/2 for bending, dt^-1 for shear); material "
         "damping (tau) lowers it";
  } else {
    a << ", a moderate amplification: the step itself is hard. A load that changes abruptly can "
         "be ramped over several steps, and a smaller dt shortens the step";
  }
  return a.str();
}

}  // namespace softarm
