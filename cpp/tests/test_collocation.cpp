// Collocation in arc length (collocation.hpp), its block LU (abd_lu.hpp) and the solver choice
// from the shooting sensitivity estimate (solver_choice.hpp).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "../src/abd_lu.hpp"
#include "softarm/auto_solver.hpp"
#include "softarm/solver_choice.hpp"
#include "softarm/stepper.hpp"
#include "test_rods.hpp"

using namespace softarm;

TEST(AbdLu, SolvesLikeADenseLu) {
  // Random almost-block-diagonal systems; against Eigen's dense LU of the same matrix. Block
  // sizes of collocation (18 and, positions eliminated, 15 unknowns per node; 6 at the base)
  // and odd ones: the last 4-column panel of a block has 2, 3 or 1 columns, the blocks are
  // padded to whole 4-column groups.
  for (const auto& [N, m0, b] :
       {std::array<int, 3>{7, 6, 18}, std::array<int, 3>{9, 6, 15}, std::array<int, 3>{5, 2, 5}}) {
  const int n = m0 + b * N;
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  AbdLu lu;
  lu.resize(N, m0, b);
  Eigen::MatrixXd D = Eigen::MatrixXd::Zero(n, n);
  for (int j = 0; j < N; ++j) {
    const int c0 = j == 0 ? 0 : m0 + b * (j - 1), ca = j == 0 ? m0 : b;
    for (int r = 0; r < b; ++r) {
      for (int c = 0; c < ca; ++c) D(b * j + r, c0 + c) = lu.A(j, r, c) = g(rng);
      for (int c = 0; c < b; ++c) D(b * j + r, c0 + ca + c) = lu.B(j, r, c) = g(rng);
    }
  }
  for (int r = 0; r < m0; ++r)
    for (int c = 0; c < b; ++c) D(b * N + r, n - b + c) = lu.T(r, c) = g(rng);
  Eigen::VectorXd rhs(n);
  for (int i = 0; i < n; ++i) rhs[i] = g(rng);
  ASSERT_TRUE(lu.factor());
  Eigen::VectorXd x = rhs;
  lu.solve(x.data());
  const Eigen::VectorXd ref = D.partialPivLu().solve(rhs);
  EXPECT_LT((x - ref).lpNorm<Eigen::Infinity>(), 1e-9 * ref.lpNorm<Eigen::Infinity>()) << "b = " << b;
  }
}

namespace {

// The soft arm of issue 10: L 0.2 m, r 1 cm, rho 1100 kg/m^3, E 3.45 kPa (gravity number
// rho g A L^3 / (E I) = 1000), clamped horizontally (local z along global x).
RodSpec soft_arm(int N, double tau = 0.0) {
  RodSpec s;
  s.length = 0.2;
  s.n_intervals = N;
  s.dim_a.assign(N + 1, 0.01);
  s.E = 1100 * 9.81 * 4 * 0.008 / (1000 * 1e-4);
  s.G = s.E / 3;
  s.rho = 1100;
  s.tau = tau;
  s.R0 << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  return s;
}

std::unique_ptr<AutoSolver> make_auto() {
  return std::make_unique<AutoSolver>(ShootingOptions{}, MultipleShootingOptions{}, CollocationOptions{});
}

}  // namespace

TEST(SolverChoice, SegmentsFollowTheSensitivityEstimate) {
  EXPECT_EQ(choose_segments(0.0, 40), 1);
  EXPECT_EQ(choose_segments(kSingleShootingExponent, 40), 1);
  const int K = ArcLength::kMaxLanes;
  EXPECT_EQ(choose_segments(kSingleShootingExponent + 0.1, 40), (5 + K - 1) / K * K);  // ceil(12.1 / 3)
  EXPECT_EQ(choose_segments(30.0, 40), (10 + K - 1) / K * K);
  EXPECT_EQ(choose_segments(30.0, 9), 9);  // rounded up, at most N
  EXPECT_EQ(choose_segments(1e6, 40), 40);  // down to one interval per segment
  // The Jacobian's RK4 steps: lambda stride ds <= 1, at most 3 intervals.
  EXPECT_EQ(choose_jacobian_stride(0.2), 3);
  EXPECT_EQ(choose_jacobian_stride(1.0 / 3.0), 3);
  EXPECT_EQ(choose_jacobian_stride(0.34), 2);
  EXPECT_EQ(choose_jacobian_stride(0.5), 2);
  EXPECT_EQ(choose_jacobian_stride(0.51), 1);
  EXPECT_EQ(choose_jacobian_stride(0.0), 1);
  EXPECT_EQ(choose_jacobian_stride(INFINITY), 1);
  // The estimate against its closed form on a uniform rod: bending sqrt(c0) (rho A / E I)^(1/4) L
  // for the steel cantilever at c0 = 1000 (trapezoidal rule, dt = 2 ms) is exactly 10.
  RodModel steel(steel_rod(40));
  Simulator sim(steel, 2e-3, -0.5);
  sim.step();
  const SensitivityEstimate e = estimate_sensitivity(steel, sim.workspace());
  EXPECT_NEAR(e.bending, 10.0, 1e-9);
  // G A with the default shear coefficient of a circle, Timoshenko's 6 (1 + nu)^2 /
  // (7 + 12 nu + 4 nu^2) at nu = 0.3 (steel_rod: G = E / 2.6)
  const double nu = 0.3, kappa = 6 * (1 + nu) * (1 + nu) / (7 + 12 * nu + 4 * nu * nu);
  const double kse = kappa * (200e9 / 2.6) * M_PI * 1e-6;
  EXPECT_NEAR(e.shear, 1000.0 * std::sqrt(8000 * M_PI * 1e-6 / kse) * 0.5, 1e-9);
  EXPECT_NEAR(e.per_interval, 10.0 / 40, 1e-9);
}

TEST(SolverChoice, AutoReportsWhatItPicked) {
  // Steel at dt = 2 ms (BDF2, exponent 8.7): single shooting. The soft arm at dt = 5 ms,
  // N = 100 (exponent 28, lambda ds 0.5): RK4 segments; at dt = 0.5 ms with N = 20
  // (lambda ds ~ 17 in shear) the staggered scheme over all nodes.
  RodModel steel(steel_rod(40));
  Simulator s(steel, 2e-3, 0.0, make_auto());
  s.workspace().env.gravity = Vec3(-9.81, 0, 0);
  for (int i = 0; i < 3; ++i) s.step();
  EXPECT_EQ(s.last_report().method, SolveMethod::Shooting);
  EXPECT_EQ(s.last_report().segments, 1);
  EXPECT_NEAR(s.last_report().sensitivity, 8.66, 0.01);

  RodModel arm(soft_arm(100));
  Simulator a(arm, 5e-3, 0.0, make_auto());
  a.workspace().env.gravity = Vec3(0, 0, -9.81);
  for (int i = 0; i < 10; ++i) a.step();
  const SolveReport& r = a.last_report();
  EXPECT_EQ(r.method, SolveMethod::Collocation);
  EXPECT_EQ(r.segments, choose_segments(r.sensitivity, 100));
  EXPECT_GT(r.segments, 1);
  EXPECT_FALSE(r.trapezoidal);

  RodModel coarse(soft_arm(20));
  Simulator c(coarse, 5e-4, 0.0, make_auto());
  c.workspace().env.gravity = Vec3(0, 0, -9.81);
  for (int i = 0; i < 10; ++i) c.step();
  EXPECT_TRUE(c.last_report().staggered);  // the staggered scheme: no node terms
  EXPECT_FALSE(c.last_report().trapezoidal);
  EXPECT_EQ(c.last_report().segments, 20);
}

TEST(Collocation, OneIntervalPerSegmentIsSingleShootingsSolution) {
  // RK4 collocation over all nodes (M = N) solves the same discrete equations as single
  // shooting: same trajectory to the solver tolerance, and no allocation in a step.
  RodModel model(steel_rod(40));
  Simulator single(model, 2e-3, 0.0);
  CollocationOptions all;
  all.segments = 40;
  Simulator colloc(model, 2e-3, 0.0, std::make_unique<CollocationSolver>(all));
  for (Simulator* s : {&single, &colloc}) {
    s->workspace().env.gravity = Vec3(-9.81, 0, 0);
    s->workspace().tip.mass = 0.02;
  }
  long allocations = 0;
  for (int i = 0; i < 30; ++i) {
    single.step();
    const long before = allocations_so_far();
    colloc.step();
    if (i >= 2) allocations += allocations_so_far() - before;  // after the first sizing
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(colloc.last_report().segments, 40);
  // Tolerance 1e-7 on positions / L: 5e-8 m.
  EXPECT_LT((single.workspace().cur.p.back() - colloc.workspace().cur.p.back()).norm(), 5e-8);
  EXPECT_LT((single.workspace().cur.n.front() - colloc.workspace().cur.n.front()).norm(),
            1e-6 * single.force_scale());
}

TEST(Collocation, TrapezoidalInArcLengthIsSecondOrder) {
  // Static elastica under a perpendicular tip load, alpha = P L^2 / (E I) = 1: tip deflection
  // 0.30172 L (Bisshopp and Drucker's table, shared/DESIGN.md 7). The curvature varies along the
  // rod, so both ends of each interval matter; the error falls 4x per halving of ds.
  auto tip_error = [](int N) {
    RodModel model(steel_rod(N));
    CollocationOptions o;
    o.scheme = ArcLengthScheme::Trapezoidal;
    Simulator sim(model, 1e-3, 0.0, std::make_unique<CollocationSolver>(o));
    const double EI = 200e9 * M_PI * 1e-12 / 4, L = 0.5;
    sim.workspace().tip.force = Vec3(EI / (L * L), 0, 0);
    sim.solve_static(2);
    return std::fabs(sim.workspace().cur.p.back().x() / L - 0.30172);
  };
  const double e10 = tip_error(10), e20 = tip_error(20);
  EXPECT_NEAR(std::log2(e10 / e20), 2.0, 0.25);
  EXPECT_LT(e20, 1e-3);
}

TEST(Collocation, RefreshesTheJacobianWhenThatIsCheaper) {
  // The soft arm of bench_rod.py (gravity number 300, N = 100, dt = 5 ms, undamped, auto: 12
  // RK4 segments). A kept factorization contracts the residual by about 0.1 per iteration,
  // a fresh one by about 0.003, and a refresh costs about six iterations: newton() refreshes
  // where its cost model says that saves work (refresh_pays), not only when a step contracts
  // by less than refresh_ratio. Measured over steps 50-150: 6.1 Newton iterations and 1.24
  // refreshes per step; with the ratio rule alone 8.2 and 0.91; with the refresh's cost taken as
  // one iteration 6.0 and 1.7.
  RodSpec spec = soft_arm(100);
  spec.E *= 1000.0 / 300.0;
  spec.G = spec.E / 3;
  RodModel model(spec);
  Simulator sim(model, 5e-3, 0.0, make_auto());
  sim.workspace().env.gravity = Vec3(0, 0, -9.81);
  for (int i = 0; i < 50; ++i) sim.step();
  long iters = 0, refreshes = 0;
  for (int i = 0; i < 100; ++i) {
    const SolveReport& r = sim.step();
    iters += r.iterations;
    refreshes += r.jacobian_updates;
  }
  EXPECT_EQ(sim.last_report().method, SolveMethod::Collocation);
  EXPECT_LT(iters / 100.0, 7.4);
  EXPECT_GT(refreshes / 100.0, 1.0);
  EXPECT_LT(refreshes / 100.0, 1.5);
}

// The steel cantilever at N = 40 bent by a tip load and released, 1.5 s at dt = 1 ms under the
// trapezoidal rule with collocation in the given arc-length scheme: the spread of its energy
// over the run, relative to its largest value (and no allocation in a step).
static double released_cantilever_energy_spread(ArcLengthScheme scheme) {
  RodModel model(steel_rod(40));
  CollocationOptions o;
  o.scheme = scheme;
  Simulator sim(model, 1e-3, -0.5, std::make_unique<CollocationSolver>(o));
  const double EI = 200e9 * M_PI * 1e-12 / 4;
  sim.workspace().tip.force = Vec3(0.1 * EI / 0.25, 0, 0);
  sim.solve_static();
  sim.workspace().tip.force.setZero();
  sim.step();
  const long before = allocations_so_far();
  double e_min = INFINITY, e_max = 0;
  for (int i = 0; i < 1500; ++i) {
    const SolveReport r = sim.step();
    EXPECT_EQ(r.staggered, scheme == ArcLengthScheme::Staggered);
    EXPECT_EQ(r.trapezoidal, scheme == ArcLengthScheme::Trapezoidal);
    const double e = sim.kinetic_energy() + sim.elastic_energy();
    e_min = std::min(e_min, e);
    e_max = std::max(e_max, e);
  }
  EXPECT_EQ(allocations_so_far() - before, 0);
  return (e_max - e_min) / e_max;
}

TEST(Collocation, TrapezoidalInBothKeepsTheEnergyOfAReleasedCantilever) {
  // The box scheme, where the RK4 stage-slot scheme's spurious modes grow under the trapezoidal
  // rule (docs/cosserat.md).
  EXPECT_LT(released_cantilever_energy_spread(ArcLengthScheme::Trapezoidal), 2e-3);
}

TEST(Collocation, StaggeredInArcLengthKeepsTheEnergyOfAReleasedCantilever) {
  // The staggered scheme: its energy (elastic at the midpoints, kinetic lumped at the nodes) is
  // conserved in the linear limit, so the drift is set by the nonlinearity and Newton's
  // tolerance.
  EXPECT_LT(released_cantilever_energy_spread(ArcLengthScheme::Staggered), 2e-4);
}

TEST(Collocation, DifferenceJacobianGivesNewtonsQuadraticRate) {
  // 40 steps of a soft arm (gravity number 100) released under gravity, with a kept
  // factorization refreshed after every step it takes: Newton's method with a correct Jacobian
  // converges quadratically, so a few iterations suffice. A wrong block (a column against the
  // wrong base or lane, a known column with the wrong sign) leaves a linear rate or no
  // convergence. RK4 (lane columns, known position columns; one interval per segment, lambda ds
  // about 0.5), the trapezoidal rule in arc length (lane rates) and the staggered scheme (its
  // midpoint and cell columns), undamped, N = 40, dt = 5 ms.
  // The RK4 columns also with steps of two and three intervals (jacobian_stride 2 and 3, here
  // lambda stride ds about 1 and 1.5): Newton then converges linearly at a rate of about the
  // Jacobian's error (1 %, 6 %). Variant 5: the staggered scheme with a strong square-law
  // drag (C = 30 kg/m^2, about 1000 x the hydrogel arm's), so that the drag term of its analytic
  // velocity columns matters to Newton's rate (without it: 10 iterations).
  for (const int variant : {0, 1, 2, 3, 4, 5}) {
    RodSpec spec = soft_arm(40);
    spec.E *= 10;  // gravity number 100: the fall stays resolved at N = 40
    spec.G = spec.E / 3;
    RodModel model(spec);
    CollocationOptions o;
    o.scheme = variant == 2 ? ArcLengthScheme::Trapezoidal : variant >= 4 ? ArcLengthScheme::Staggered : ArcLengthScheme::RK4;
    o.jacobian_stride = variant == 1 ? 2 : variant == 3 ? 3 : 1;
    o.refresh_ratio = 0.0;
    Simulator sim(model, 5e-3, 0.0, std::make_unique<CollocationSolver>(o));
    sim.workspace().env.gravity = Vec3(0, 0, -9.81);
    if (variant == 5) sim.workspace().env.drag = 30.0 * Mat3::Identity();
    int worst = 0;
    for (int i = 0; i < 40; ++i) worst = std::max(worst, sim.step().iterations);
    EXPECT_LE(worst, 4) << (variant == 0 ? "RK4" : variant == 2 ? "trapezoidal" : variant == 4 ? "staggered" : variant == 5 ? "staggered, drag" : "RK4, stride 2 or 3: ")
                        << o.jacobian_stride;
  }
  EXPECT_THROW(CollocationSolver(CollocationOptions{ArcLengthScheme::RK4, 0, 1e-7, 60, 0.25, 4}), InvalidArgument);
}
