// C++ unit tests of the core against closed-form answers (shared/DESIGN.md section 7).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "softarm/auto_solver.hpp"
#include "softarm/stepper.hpp"
#include "test_rods.hpp"

// Count heap allocations so a test can assert that a time step allocates nothing.
// GCC 12 wrongly reports free() on memory from this malloc-based operator new once it is
// inlined (-Wmismatched-new-delete); the pairs below are matched by construction.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
static std::atomic<long> g_allocs{0};
void* operator new(std::size_t n) {
  g_allocs++;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
long allocations_so_far() { return g_allocs.load(); }  // for the other test files
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace softarm;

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
  for (ShootingJacobian jac : {ShootingJacobian::FreshEachSolve, ShootingJacobian::Broyden}) {
    ShootingOptions opt;
    opt.jacobian = jac;
    Simulator sim(model, 2e-3, 0.0, std::make_unique<ShootingSolver>(opt));
    sim.workspace().tip.mass = 0.02;
    sim.workspace().env.gravity = Vec3(-9.81, 0, 0);
    sim.step();
    sim.step();
    const long before = g_allocs.load();
    // Long enough for the warm start's linear prediction (WarmStart::kHistory steps) to take over.
    for (int i = 0; i < 40; ++i) sim.step();
    EXPECT_EQ(g_allocs.load() - before, 0);
  }
}

// A velocity-proportional load, f = -c R q, to exercise the per-lane NodeTerm path.
struct LinearDamper : NodeTerm {
  double c = 0.05;
  void add(const PointKinematics& k, const Vec3&, const Vec3&, int, Vec3& f, Vec3& l) override {
    f -= c * (*k.R * k.q);
    l -= 1e-4 * c * (*k.R * k.w);
  }
};

TEST(Lanes, ResidualsMatchScalarIntegration) {
  // Every load path at once, mid-motion: the side-by-side integration must reproduce the
  // scalar one lane by lane (up to rounding).
  RodSpec spec = steel_rod(30);
  spec.tau = 1e-3;
  RodModel model(spec);
  LinearDamper damper;
  for (bool with_term : {false, true}) {
    Simulator sim(model, 2e-3, 0.0);
    Workspace& ws = sim.workspace();
    ws.env.gravity = Vec3(-9.81, 0.5, 0);
    ws.env.fluid_density = 1000;
    ws.env.drag = Mat3::Identity() * 2.0;
    ws.tip.mass = 0.02;
    ws.tip.force = Vec3(0, 0.05, 0);
    ws.tip.follower_moment = Vec3(0, 0, 1e-3);
    for (auto& f : ws.f_ext) f = Vec3(0, 0.01, 0);
    if (with_term) sim.add_term(&damper);
    for (int i = 0; i < 10; ++i) sim.step();
    sim.step();  // leaves the caches and histories of this step in place
    ArcLength ode(sim.model(), ws);
    ode.terms = with_term ? std::vector<NodeTerm*>{&damper} : std::vector<NodeTerm*>{};
    Eigen::Matrix<double, 6, 4> X, R;
    for (int l = 0; l < 4; ++l) X.col(l) = ws.warm_start.last();
    X(0, 1) += 1e-5;
    X(4, 2) -= 2e-5;
    X.col(3) += Eigen::Matrix<double, 6, 1>::Constant(3e-6);
    ASSERT_TRUE(ode.residual_lanes(X.data(), R.data(), 4));
    for (int l = 0; l < 4; ++l) {
      Eigen::Matrix<double, 6, 1> r;
      ASSERT_TRUE(ode.residual(X.col(l).data(), r.data()));
      for (int i = 0; i < 6; ++i) EXPECT_NEAR(R(i, l), r[i], 1e-9 * (1 + std::fabs(r[i]))) << "lane " << l;
    }
    EXPECT_GT((R.col(1) - R.col(0)).norm(), 1e-3);  // the perturbations matter
  }
}

namespace {
// A damped steel rod (N = 30) under gravity and drag after 7 steps: the histories and caches of
// a moving rod, for lane integrations against scalar ones.
struct MovingSteelRod {
  RodModel model{[] {
    RodSpec s = steel_rod(30);
    s.tau = 1e-3;
    return s;
  }()};
  Simulator sim{model, 2e-3, 0.0};
  MovingSteelRod() {
    sim.workspace().env.gravity = Vec3(-9.81, 0.5, 0);
    sim.workspace().env.drag = Mat3::Identity() * 2.0;
    for (int i = 0; i < 7; ++i) sim.step();
  }
};
}  // namespace

TEST(ArcLength, LaneSegmentsIntegrateLikeScalarSegments) {
  // integrate_lanes over an interior segment from different start states (the difference
  // columns of collocation) against integrate() of each state alone.
  MovingSteelRod rod;
  Workspace& ws = rod.sim.workspace();
  ArcLength ode(rod.sim.model(), ws);
  State y0;
  ode.base_state(ws.warm_start.last().data(), y0);
  ASSERT_TRUE(ode.integrate(0, 7, y0));  // a start state at node 7
  const int K = ArcLength::kMaxLanes;
  std::vector<State> ys(K, y0);
  for (int l = 1; l < K; ++l) ys[l][11 + l] += 1e-4 * l;  // n, m components
  std::vector<State> lanes = ys;
  ASSERT_TRUE(ode.integrate_lanes(7, 19, lanes.data(), K));
  for (int l = 0; l < K; ++l) {
    State y = ys[l];
    ASSERT_TRUE(ode.integrate(7, 19, y));
    EXPECT_LT((lanes[l] - y).lpNorm<Eigen::Infinity>(), 1e-10 * (1 + y.lpNorm<Eigen::Infinity>())) << "lane " << l;
  }
  EXPECT_GT((lanes[1] - lanes[0]).norm(), 1e-6);  // the perturbations matter
  EXPECT_THROW(ode.integrate_lanes(7, 31, lanes.data(), K), InvalidArgument);
  // Steps of two and three intervals: RK4 of step 2 ds and 3 ds, close to the single steps but
  // not the same. Their differences to the single steps grow like a high power of the step
  // (5.3 asymptotically; 3.2 measured on this rod, lambda ds not small): midpoint stages at the
  // wrong slot (the node before the midpoint) make stride 3 about 100x worse (measured: 0.11 of
  // the state, a ratio of 270). 12 intervals: 6 or 4 whole steps; 11: a last single step
  // (stride 2), a last step of two intervals (stride 3).
  for (const int j1 : {19, 18}) {
    std::vector<State> fine = ys, two = ys, three = ys;
    ASSERT_TRUE(ode.integrate_lanes(7, j1, fine.data(), K, 1));
    ASSERT_TRUE(ode.integrate_lanes(7, j1, two.data(), K, 2));
    ASSERT_TRUE(ode.integrate_lanes(7, j1, three.data(), K, 3));
    const double y = fine[0].lpNorm<Eigen::Infinity>();
    const double d2 = (two[0] - fine[0]).lpNorm<Eigen::Infinity>(), d3 = (three[0] - fine[0]).lpNorm<Eigen::Infinity>();
    EXPECT_LT(d3, 5e-3 * y) << j1;
    EXPECT_GT(d2, 1e-11 * y) << j1;
    if (j1 == 19) {
      EXPECT_GT(d3 / d2, 2.0);
      EXPECT_LT(d3 / d2, 8.0);
    }
  }
  std::vector<State> coarse = ys;
  EXPECT_THROW(ode.integrate_lanes(7, 19, coarse.data(), K, 4), InvalidArgument);
}

TEST(ArcLength, SegmentGroupsIntegrateAndRecordLikeScalarSegments) {
  // integrate_segment_group (collocation's residual sweeps: segments of unequal length side by
  // side, one per lane, constants packed once per step) against integrate() of each segment
  // alone: end states, recorded node outputs and slot values. 7 segments: a full group and a
  // group of 3 lanes (K = 4), lengths 4 and 5.
  MovingSteelRod rod;
  Workspace& ws = rod.sim.workspace();
  ArcLength ode(rod.sim.model(), ws);
  const int M = 7;
  std::vector<int> jb(M + 1);
  for (int i = 0; i <= M; ++i) jb[i] = i * 30 / M;
  std::vector<State> starts(M);
  ode.base_state(ws.warm_start.last().data(), starts[0]);
  for (int i = 0; i + 1 < M; ++i) {  // the committed solution's states, slightly disturbed
    starts[i + 1] = starts[i];
    ASSERT_TRUE(ode.integrate(jb[i], jb[i + 1], starts[i + 1]));
    starts[i + 1][13] += 1e-3 * i;
  }
  std::vector<State> ends = starts;
  ode.begin_segment_sweeps(jb);
  const int K = ArcLength::kMaxLanes;
  for (int g = 0; g * K < M; ++g) ASSERT_TRUE(ode.integrate_segment_group(g, &ends[g * K]));
  ode.record_segment_sweep();
  const NodeStates lanes_rec = ws.trial;
  const std::vector<SlotValues> lanes_slots = ws.slot_trial;
  for (int i = 0; i < M; ++i) {
    State y = starts[i];
    ASSERT_TRUE(ode.integrate(jb[i], jb[i + 1], y));
    EXPECT_LT((ends[i] - y).lpNorm<Eigen::Infinity>(), 1e-10 * (1 + y.lpNorm<Eigen::Infinity>())) << "segment " << i;
  }
  for (int j = 0; j < 30; ++j) {
    EXPECT_LT((lanes_rec.p[j] - ws.trial.p[j]).norm(), 1e-12) << "node " << j;
    EXPECT_LT((lanes_rec.R[j] - ws.trial.R[j]).norm(), 1e-12) << "node " << j;
    EXPECT_LT((lanes_rec.n[j] - ws.trial.n[j]).norm(), 1e-9 * (1 + ws.trial.n[j].norm())) << "node " << j;
    EXPECT_LT((lanes_rec.u[j] - ws.trial.u[j]).norm(), 1e-9 * (1 + ws.trial.u[j].norm())) << "node " << j;
    EXPECT_LT((lanes_rec.q[j] - ws.trial.q[j]).norm(), 1e-12) << "node " << j;
    for (int st = 0; st < 4; ++st) {
      const SlotValues &a = lanes_slots[4 * j + st], &b = ws.slot_trial[4 * j + st];
      EXPECT_LT((a.ev - b.ev).norm() + (a.eu - b.eu).norm(), 1e-12 + 1e-9 * b.eu.norm()) << "slot " << 4 * j + st;
      EXPECT_LT((a.q - b.q).norm() + (a.w - b.w).norm(), 1e-12) << "slot " << 4 * j + st;
    }
  }
  EXPECT_THROW(ode.integrate_segment_group(2, ends.data()), InvalidArgument);
}

TEST(WarmStart, LinearPredictionIsExactForRingingModes) {
  // Six outputs of one linear system: a constant plus two damped modes with shared poles and
  // different amplitudes per component. Differences obey an order-4 recurrence exactly.
  using Vec6 = WarmStart::Vec6;
  auto x_at = [](int k) {
    Vec6 x;
    for (int i = 0; i < 6; ++i)
      x[i] = 0.3 * i + (1.0 + i) * std::pow(0.99, k) * std::cos(0.45 * k + i) +
             0.2 * (i - 2.5) * std::pow(0.97, k) * std::cos(1.3 * k - 0.5 * i);
    return x;
  };
  WarmStart ws;
  ws.restart(x_at(0));
  double err_quad = 0, err_pred = 0;
  for (int k = 1; k < 40; ++k) {
    const Vec6 g = ws.guess();
    if (k >= WarmStart::kHistory + 2) {
      err_pred = std::max(err_pred, (g - x_at(k)).lpNorm<Eigen::Infinity>());
      EXPECT_EQ(ws.last_choice(), 2);
      const Vec6 quad = 3.0 * (x_at(k - 1) - x_at(k - 2)) + x_at(k - 3);
      err_quad = std::max(err_quad, (quad - x_at(k)).lpNorm<Eigen::Infinity>());
    }
    ws.accept(x_at(k));
  }
  EXPECT_LT(err_pred, 1e-9);
  EXPECT_GT(err_quad, 1e-2);
  // A guess handed in by a controller is used once.
  const Vec6 given = Vec6::Constant(7.0);
  ws.set_next(given);
  EXPECT_EQ(ws.guess(), given);
  EXPECT_EQ(ws.last_choice(), -1);
  ws.accept(x_at(40));
  EXPECT_NE(ws.guess(), given);
}

TEST(Dynamics, RingingCantileverNeedsAboutOneNewtonIterationPerStep) {
  // The steel benchmark of bench/bench_rod.py: with the warm-start prediction and a fresh
  // difference Jacobian, single shooting converges in about one iteration per step.
  RodModel model(steel_rod(40));
  Simulator sim(model, 2e-3, 0.0, std::make_unique<ShootingSolver>());
  sim.workspace().tip.mass = 0.02;
  sim.workspace().env.gravity = Vec3(-9.81, 0, 0);
  for (int i = 0; i < 50; ++i) sim.step();
  long iters = 0;
  for (int i = 0; i < 300; ++i) iters += sim.step().iterations;
  EXPECT_LT(iters / 300.0, 1.5);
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
  // Trapezoidal rule at dt = 1 ms, released steel rod: single shooting loses the Newton basin
  // (docs/cosserat.md).
  RodModel model(steel_rod(40));
  const double EI = 200e9 * M_PI * 1e-12 / 4;
  auto run = [&](std::unique_ptr<BoundarySolver> solver) {
    Simulator sim(model, 1e-3, -0.5, std::move(solver));
    const Vec3 P(0.1 * EI / 0.25, 0, 0);
    sim.workspace().tip.force = P;
    sim.solve_static();
    for (int i = 0; i < 800; ++i) {
      const double lam = 0.5 * (1 + std::cos(M_PI * std::min((sim.time() + 1e-3) / 0.01, 1.0)));
      sim.workspace().tip.force = lam * P;
      sim.step();
    }
    return sim.time();
  };
  EXPECT_THROW(run(std::make_unique<ShootingSolver>()), ConvergenceError);
  EXPECT_NEAR(run(std::make_unique<AutoSolver>(ShootingOptions{}, MultipleShootingOptions{})), 0.8, 1e-9);
}

// Actuator inputs changed between steps (actuators.hpp): neither setting them nor the steps
// that integrate them allocate, with single or multiple shooting.
TEST(Actuators, ChangingTensionsBetweenStepsDoesNotAllocate) {
  RodSpec spec = steel_rod(20);
  RodModel model(spec);
  Simulator single(model, 2e-3, 0.0);
  Simulator multi(model, 2e-3, 0.0, std::make_unique<MultipleShootingSolver>());
  for (Simulator* s : {&single, &multi}) {
    const int a = s->workspace().actuators.add(model, 0.0, 0.25, {Eigen::Vector2d(5e-4, 0), Eigen::Vector2d(0, 5e-4)});
    double T[2] = {-0.5, 0.2};
    s->workspace().actuators.set_tensions(a, T, 2);
    for (int i = 0; i < 3; ++i) s->step();
    const long before = g_allocs.load();
    for (int i = 0; i < 5; ++i) {
      T[0] = -0.5 - 0.1 * i;
      s->workspace().actuators.set_tensions(a, T, 2);
      s->step();
    }
    EXPECT_EQ(g_allocs.load() - before, 0);
  }
}
