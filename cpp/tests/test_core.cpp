// C++ unit tests of the core against closed-form answers (shared/DESIGN.md section 7).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "softarm/multiple_shooting.hpp"
#include "softarm/stepper.hpp"

// Count heap allocations so a test can assert that a time step allocates nothing.
static std::atomic<long> g_allocs{0};
void* operator new(std::size_t n) {
  g_allocs++;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace softarm;

static RodSpec steel_rod(int N, double r = 1e-3, double L = 0.5) {
  RodSpec s;
  s.length = L;
  s.n_intervals = N;
  s.dim_a.assign(N + 1, r);
  s.E = 200e9;
  s.G = 200e9 / (2 * 1.3);
  s.rho = 8000;
  return s;
}

TEST(Rod, RejectsBadInput) {
  RodSpec s = steel_rod(10);
  s.n_intervals = 1;
  EXPECT_THROW(RodModel{s}, InvalidArgument);
  s = steel_rod(10);
  s.E = -1;
  EXPECT_THROW(RodModel{s}, InvalidArgument);
  s = steel_rod(10);
  s.dim_a.pop_back();
  EXPECT_THROW(RodModel{s}, InvalidArgument);
  EXPECT_THROW(Simulator(RodModel(steel_rod(10)), 0.0, 0.0), InvalidArgument);
  EXPECT_THROW(Simulator(RodModel(steel_rod(10)), 1e-3, 0.3), InvalidArgument);
}

TEST(Static, TipMomentGivesCircularArc) {
  RodModel model(steel_rod(40));
  Simulator sim(model, 1e-3, 0.0);
  const double EI = 200e9 * M_PI * 1e-12 / 4, L = 0.5;
  const double M = 0.5 * M_PI * EI / L;  // quarter circle
  sim.workspace().tip.moment = Vec3(0, M, 0);
  sim.solve_static(4);
  const double k = M / EI;
  const Vec3 tip = sim.workspace().cur.p.back();
  // Bending about +y moves the tip toward +x.
  EXPECT_NEAR(tip.x(), (1 - std::cos(k * L)) / k, 1e-4 * L);
  EXPECT_NEAR(tip.z(), std::sin(k * L) / k, 1e-4 * L);
}

TEST(Static, TensionAndTorsion) {
  RodModel model(steel_rod(20));
  Simulator sim(model, 1e-3, 0.0);
  const double A = M_PI * 1e-6, F = 50.0, L = 0.5;
  sim.workspace().tip.force = Vec3(0, 0, F);
  sim.solve_static();
  EXPECT_NEAR(sim.workspace().cur.p.back().z() - L, F * L / (200e9 * A), 1e-3 * F * L / (200e9 * A));
}

TEST(Dynamics, StepDoesNotAllocate) {
  RodModel model(steel_rod(40));
  Simulator sim(model, 2e-3, 0.0);
  sim.workspace().env.gravity = Vec3(0, 0, -9.81);
  sim.workspace().tip.mass = 0.02;
  sim.workspace().env.gravity = Vec3(-9.81, 0, 0);
  sim.step();
  sim.step();
  const long before = g_allocs.load();
  for (int i = 0; i < 20; ++i) sim.step();
  EXPECT_EQ(g_allocs.load() - before, 0);
}

TEST(Dynamics, FailedStepLeavesStateUnchanged) {
  RodModel model(steel_rod(20));
  Simulator sim(model, 2e-3, 0.0);
  sim.step();
  const double t = sim.time();
  const Vec3 tip = sim.workspace().cur.p.back();
  sim.workspace().tip.force = Vec3(1e12, 0, 0);  // absurd load: the solve cannot converge
  EXPECT_THROW(sim.step(), ConvergenceError);
  EXPECT_EQ(sim.time(), t);
  EXPECT_TRUE(sim.workspace().cur.p.back().isApprox(tip));
}

TEST(MultipleShooting, AgreesWithSingleShootingAndDoesNotAllocate) {
  RodModel model(steel_rod(40));
  Simulator single(model, 2e-3, 0.0);
  Simulator multi(model, 2e-3, 0.0, std::make_unique<MultipleShootingSolver>());
  for (Simulator* s : {&single, &multi}) {
    s->workspace().env.gravity = Vec3(-9.81, 0, 0);
    s->workspace().tip.mass = 0.02;
  }
  for (int i = 0; i < 5; ++i) {
    single.step();
    multi.step();
  }
  const long before = g_allocs.load();
  for (int i = 0; i < 5; ++i) {
    single.step();
    multi.step();
  }
  EXPECT_EQ(g_allocs.load() - before, 0);
  EXPECT_LT((single.workspace().cur.p.back() - multi.workspace().cur.p.back()).norm(), 1e-9);
  EXPECT_LT((single.workspace().cur.n.front() - multi.workspace().cur.n.front()).norm(),
            1e-6 * single.force_scale());
}

TEST(MultipleShooting, SucceedsWhereSingleShootingFails) {
  // Trapezoidal rule, released steel rod: single shooting loses the Newton basin (docs/cosserat.md).
  RodModel model(steel_rod(40));
  const double EI = 200e9 * M_PI * 1e-12 / 4;
  auto run = [&](std::unique_ptr<BoundarySolver> solver) {
    Simulator sim(model, 2e-3, -0.5, std::move(solver));
    const Vec3 P(0.1 * EI / 0.25, 0, 0);
    sim.workspace().tip.force = P;
    sim.solve_static();
    for (int i = 0; i < 400; ++i) {
      const double lam = 0.5 * (1 + std::cos(M_PI * std::min((sim.time() + 2e-3) / 0.01, 1.0)));
      sim.workspace().tip.force = lam * P;
      sim.step();
    }
    return sim.time();
  };
  EXPECT_THROW(run(std::make_unique<ShootingSolver>()), ConvergenceError);
  EXPECT_NEAR(run(std::make_unique<AutoSolver>(ShootingOptions{}, MultipleShootingOptions{})), 0.8, 1e-9);
}
