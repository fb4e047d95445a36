// Multiple shooting where single shooting loses the Newton basin: the undamped steel cantilever
// integrated by the trapezoidal rule (alpha = -0.5) at dt = 1 ms and 0.5 ms (k L ~ 14 .. 20).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "softarm/auto_solver.hpp"
#include "softarm/stepper.hpp"
#include "test_rods.hpp"

using namespace softarm;

namespace {

struct Release {
  double e_min = INFINITY, e_max = -INFINITY, e_ref = 0;
  double mean_iterations = 0;
  double t_end = 0;
  Vec3 tip;
};

// Static deflection by a tip force and an opposite load on the outer half, both released over
// 10 ms by a cosine ramp; then free vibration. No damping and, after the release, no external
// force: the trapezoidal rule keeps the energy constant (up to its nonlinear error).
Release run_release(int N, double dt, double t_end, std::unique_ptr<BoundarySolver> solver) {
  RodModel model(steel_rod(N));
  Simulator sim(model, dt, -0.5, std::move(solver));
  Workspace& ws = sim.workspace();
  const double L = 0.5, EI = 200e9 * M_PI * 1e-12 / 4;
  const double P = 0.02 * 3 * EI / (L * L);
  auto set = [&](double lam) {
    ws.tip.force = Vec3(lam * P, 0, 0);
    for (int j = 0; j <= N; ++j) ws.f_ext[j] = Vec3(j >= N / 2 ? -1.6 * lam * P / L : 0.0, 0, 0);
  };
  set(1.0);
  sim.solve_static();
  Release r;
  const int steps = static_cast<int>(t_end / dt + 0.5);
  long iters = 0;
  for (int i = 0; i < steps; ++i) {
    set(0.5 * (1 + std::cos(M_PI * std::min((sim.time() + dt) / 0.01, 1.0))));
    iters += sim.step().iterations;
    if (sim.time() >= 0.02 - 1e-12) {
      const double e = sim.kinetic_energy() + sim.elastic_energy();
      if (r.e_ref == 0) r.e_ref = e;
      r.e_min = std::min(r.e_min, e);
      r.e_max = std::max(r.e_max, e);
    }
  }
  r.mean_iterations = static_cast<double>(iters) / steps;
  r.t_end = sim.time();
  r.tip = ws.cur.p.back();
  return r;
}

}  // namespace

TEST(MultipleShooting, TrapezoidalReleaseAtOneMillisecondConservesEnergy) {
  // N = 80: the slowest growth of the trapezoidal rule's spurious mode (see the next tests).
  const Release r = run_release(80, 1e-3, 1.2, std::make_unique<AutoSolver>(ShootingOptions{}, MultipleShootingOptions{}));
  EXPECT_NEAR(r.t_end, 1.2, 1e-9);
  EXPECT_LT((r.e_max - r.e_min) / r.e_ref, 1e-3);  // measured 3e-4
  EXPECT_LT(r.mean_iterations, 5.0);               // measured 3.1 (before: 14)
}

TEST(MultipleShooting, FewIterationsAtHalfAMillisecond) {
  // k L ~ 20: single shooting alone fails within 10 steps; AutoSolver's single-shooting attempts
  // needed ~80 iterations per step. Reference: other segments (10 of 4 intervals) and tol 1e-11.
  const Release m = run_release(40, 5e-4, 0.12, std::make_unique<MultipleShootingSolver>());
  MultipleShootingOptions tight;
  tight.segments = 10;
  tight.tol = 1e-11;
  const Release s = run_release(40, 5e-4, 0.12, std::make_unique<MultipleShootingSolver>(tight));
  EXPECT_LT(m.mean_iterations, 4.0);
  EXPECT_LT((m.tip - s.tip).norm(), 1e-8);
  // The energy measure (nodal quadrature) fluctuates by 1.8e-3 here, as with single shooting.
  EXPECT_LT((m.e_max - m.e_min) / m.e_ref, 3e-3);
  EXPECT_NEAR(m.e_max, s.e_max, 1e-6 * s.e_max);
}

TEST(MultipleShooting, TrapezoidalRunStaysBoundedForSeconds) {
  // The trapezoidal rule maps spurious right-half-plane eigenvalues of the RK4 stage-slot scheme
  // outside the unit circle; with the last stage's rate taken from its node (update_history) the
  // growth is slow: energy within 1.4e-3 over 5 s at N = 40, dt = 2 ms, and over 3 s at
  // dt = 1 ms (it still grows later: 5.9 by 5 s at 1 ms). Before, the dt = 2 ms run failed at
  // t = 3.5 s and the dt = 1 ms run at t = 0.8 s.
  for (const auto& [dt, t_end] : {std::pair{2e-3, 5.0}, std::pair{1e-3, 3.0}}) {
    const Release r = run_release(40, dt, t_end, std::make_unique<AutoSolver>(ShootingOptions{}, MultipleShootingOptions{}));
    EXPECT_NEAR(r.t_end, t_end, 1e-9);
    EXPECT_LT((r.e_max - r.e_min) / r.e_ref, 5e-3) << "dt " << dt;
  }
}
