// Segment-spanning actuators as internal loads (actuators.hpp) against the analytic arcs that
// moment balance predicts for the linear constitutive law (3.8): a straight rod whose span
// carries element forces T_i at offsets r_i takes the uniform strains
//   v_z - 1 = -sum T / (E A),   u = -sum T (r_i x e3) / (E I),
// i.e. a pressurized chamber (T = -p A) at (r, 0) gives u_y = -p A r / (E I), v_z - 1 = p A / (E A).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "softarm/multiple_shooting.hpp"
#include "softarm/stepper.hpp"

using namespace softarm;

namespace {

constexpr double kL = 0.2, kR = 0.01, kE = 1e6, kRho = 1000;
const double kA = M_PI * kR * kR, kI = M_PI * kR * kR * kR * kR / 4;

RodSpec soft_rod(int N) {
  RodSpec s;
  s.length = kL;
  s.n_intervals = N;
  s.dim_a.assign(N + 1, kR);
  s.E = kE;
  s.G = kE / 3;
  s.rho = kRho;
  return s;
}

std::unique_ptr<BoundarySolver> make_solver(bool multiple) {
  if (multiple) return std::make_unique<MultipleShootingSolver>();
  return std::make_unique<ShootingSolver>();
}

// Tip of a uniformly bent (about local y, curvature k per reference length) and stretched
// (factor 1 + eps) straight rod of reference length l, from the origin along e3.
Vec3 arc_tip(double k, double eps, double l) {
  if (k == 0) return Vec3(0, 0, (1 + eps) * l);
  return Vec3((1 + eps) * (1 - std::cos(k * l)) / k, 0, (1 + eps) * std::sin(k * l) / k);
}

class ActuatorStatics : public ::testing::TestWithParam<bool> {};

TEST_P(ActuatorStatics, ChamberBendsIntoTheMomentBalanceArc) {
  const int N = 20;
  RodModel model(soft_rod(N));
  Simulator sim(model, 1e-3, 0.0, make_solver(GetParam()));
  Workspace& ws = sim.workspace();
  const double r = 0.005, area = 2e-5;
  const double p = 5.0 * kE * kI / (area * r);  // curvature 5 /m: one radian over the rod
  const int a = ws.actuators.add(model, 0.0, kL, {Eigen::Vector2d(r, 0)});
  const double T = -p * area;
  ws.actuators.set_tensions(a, &T, 1);
  sim.solve_static(4);
  const double k = -p * area * r / (kE * kI), eps = p * area / (kE * kA);
  for (int j = 0; j <= N; ++j) {
    EXPECT_NEAR(ws.cur.u[j].y(), k, 1e-9 * std::abs(k)) << "node " << j;
    EXPECT_NEAR(ws.cur.u[j].x(), 0.0, 1e-9 * std::abs(k));
    EXPECT_NEAR(ws.cur.v[j].z() - 1, eps, 1e-9 * eps);
    EXPECT_NEAR(ws.cur.v[j].x(), 0.0, 1e-9 * eps);
    EXPECT_LT(ws.cur.n[j].norm(), 1e-9 * kE * kA * eps);  // free: the total wrench vanishes
    EXPECT_LT(ws.cur.m[j].norm(), 1e-9 * kE * kI * std::abs(k));
  }
  // RK4 integrates the rotation with an O(ds^4) error only: 1e-8 of L at N = 20.
  EXPECT_LT((ws.cur.p[N] - arc_tip(k, eps, kL)).norm(), 1e-7 * kL);
  EXPECT_LT(ws.cur.p[N].x(), 0.0);  // it bends away from the chamber at +x
}

TEST_P(ActuatorStatics, FourEqualChambersOnlyExtend) {
  const int N = 16;
  RodModel model(soft_rod(N));
  Simulator sim(model, 1e-3, 0.0, make_solver(GetParam()));
  Workspace& ws = sim.workspace();
  const double r = 0.006, area = 1.5e-5, p = 4e4;
  const int a = ws.actuators.add(model, 0.0, kL,
                                 {Eigen::Vector2d(r, 0), Eigen::Vector2d(0, r), Eigen::Vector2d(-r, 0),
                                  Eigen::Vector2d(0, -r)});
  const double T[4] = {-p * area, -p * area, -p * area, -p * area};
  ws.actuators.set_tensions(a, T, 4);
  sim.solve_static();
  const double eps = 4 * p * area / (kE * kA);
  for (int j = 0; j <= N; ++j) {
    EXPECT_LT(ws.cur.u[j].norm(), 1e-10) << "node " << j;
    EXPECT_NEAR(ws.cur.v[j].z() - 1, eps, 1e-9 * eps);
  }
  EXPECT_LT((ws.cur.p[N] - Vec3(0, 0, (1 + eps) * kL)).norm(), 1e-9 * kL);  // solver tolerance
}

TEST_P(ActuatorStatics, ContractileElementBendsTowardsItself) {
  const int N = 20;
  RodModel model(soft_rod(N));
  Simulator sim(model, 1e-3, 0.0, make_solver(GetParam()));
  Workspace& ws = sim.workspace();
  const double r = 0.004, T = 0.8;
  const int a = ws.actuators.add(model, 0.0, kL, {Eigen::Vector2d(r, 0)});
  ws.actuators.set_tensions(a, &T, 1);
  sim.solve_static();
  const double k = T * r / (kE * kI), eps = -T / (kE * kA);
  for (int j = 0; j <= N; ++j) {
    EXPECT_NEAR(ws.cur.u[j].y(), k, 1e-9 * k);
    EXPECT_NEAR(ws.cur.v[j].z() - 1, eps, 1e-9 * std::abs(eps));
  }
  EXPECT_GT(ws.cur.p[N].x(), 0.0);
  EXPECT_LT((ws.cur.p[N] - arc_tip(k, eps, kL)).norm(), 1e-7 * kL);
}

TEST_P(ActuatorStatics, PartialSpanLeavesTheRestStraight) {
  const int N = 20;
  RodModel model(soft_rod(N));
  Simulator sim(model, 1e-3, 0.0, make_solver(GetParam()));
  Workspace& ws = sim.workspace();
  const double r = 0.005, area = 2e-5, p = 2e5;
  const int a = ws.actuators.add(model, 0.0, kL / 2, {Eigen::Vector2d(0, r)});  // chamber at +y
  const double T = -p * area;
  ws.actuators.set_tensions(a, &T, 1);
  sim.solve_static(2);
  // A chamber at (0, r) gives u_x = +p A r / (E I): it bends the span towards -y.
  const double k = p * area * r / (kE * kI), eps = p * area / (kE * kA);
  for (int j = 0; j <= N; ++j) {
    if (j < N / 2) {
      EXPECT_NEAR(ws.cur.u[j].x(), k, 1e-9 * k) << "node " << j;
      EXPECT_NEAR(ws.cur.v[j].z() - 1, eps, 1e-9 * eps);
    } else {  // from the span's end on (a node reports the interval that starts there)
      EXPECT_LT(ws.cur.u[j].norm(), 1e-9 * k) << "node " << j;
      EXPECT_NEAR(ws.cur.v[j].z(), 1.0, 1e-12);
    }
  }
  // Proximal half: an arc about x; distal half: a straight line along its end tangent.
  const double th = k * kL / 2;
  const Vec3 mid(0, -(1 + eps) * (1 - std::cos(th)) / k, (1 + eps) * std::sin(th) / k);
  const Vec3 tip = mid + (kL / 2) * Vec3(0, -std::sin(th), std::cos(th));
  EXPECT_LT((ws.cur.p[N / 2] - mid).norm(), 1e-8 * kL);
  EXPECT_LT((ws.cur.p[N] - tip).norm(), 1e-8 * kL);
}

INSTANTIATE_TEST_SUITE_P(SingleAndMultipleShooting, ActuatorStatics, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& i) {
                           return i.param ? std::string("multiple") : std::string("single");
                         });

// The side-by-side (SIMD lane) integration of single shooting's difference Jacobian must see
// the actuators exactly as the scalar integration does, for arbitrary guesses and in a
// dynamic step (c0 > 0, histories).
TEST(Actuators, LaneResidualsEqualScalarResiduals) {
  const int N = 12;
  RodSpec spec = soft_rod(N);
  spec.tau = 0.02;
  RodModel model(spec);
  Simulator sim(model, 2e-3, 0.0);
  Workspace& ws = sim.workspace();
  const int a = ws.actuators.add(model, 0.05, kL,
                                 {Eigen::Vector2d(0.004, 0.001), Eigen::Vector2d(-0.003, 0.002)});
  const double T[2] = {-3.0, 1.5};
  ws.actuators.set_tensions(a, T, 2);
  ws.env.gravity = Vec3(0, -9.81, 0);
  sim.step();
  sim.step();  // caches and histories of a dynamic step are in place
  ArcLength ode(model, ws);
  double X[6 * ArcLength::kMaxLanes], Rl[6 * ArcLength::kMaxLanes];
  for (int l = 0; l < ArcLength::kMaxLanes; ++l)
    for (int i = 0; i < 6; ++i) X[6 * l + i] = 0.3 * std::sin(1.0 + i + 7.0 * l);
  ASSERT_TRUE(ode.residual_lanes(X, Rl, ArcLength::kMaxLanes));
  for (int l = 0; l < ArcLength::kMaxLanes; ++l) {
    double r[6];
    ASSERT_TRUE(ode.residual(X + 6 * l, r));
    for (int i = 0; i < 6; ++i) EXPECT_NEAR(Rl[6 * l + i], r[i], 1e-9 * (1 + std::abs(r[i]))) << l << " " << i;
  }
  // And the actuators matter in this comparison: without them the residual changes.
  double r_on[6], r_off[6];
  ode.residual(X, r_on);
  const double zero[2] = {0, 0};
  ws.actuators.set_tensions(a, zero, 2);
  ode.residual(X, r_off);
  double diff = 0;
  for (int i = 0; i < 6; ++i) diff += std::abs(r_on[i] - r_off[i]);
  EXPECT_GT(diff, 1e-3);
}

TEST(Actuators, RejectsBadSpansOffsetsAndTensions) {
  RodModel model(soft_rod(10));
  Workspace ws(model);
  EXPECT_THROW(ws.actuators.add(model, 0.0, 0.03, {Eigen::Vector2d(0.001, 0)}), InvalidArgument);  // not a node
  EXPECT_THROW(ws.actuators.add(model, 0.1, 0.1, {Eigen::Vector2d(0.001, 0)}), InvalidArgument);
  EXPECT_THROW(ws.actuators.add(model, 0.0, 0.3, {Eigen::Vector2d(0.001, 0)}), InvalidArgument);
  EXPECT_THROW(ws.actuators.add(model, 0.0, 0.2, {}), InvalidArgument);
  const int a = ws.actuators.add(model, 0.0, 0.2, {Eigen::Vector2d(0.001, 0)});
  const double two[2] = {1, 1}, bad = NAN;
  EXPECT_THROW(ws.actuators.set_tensions(a, two, 2), InvalidArgument);
  EXPECT_THROW(ws.actuators.set_tensions(a, &bad, 1), InvalidArgument);
  EXPECT_THROW(ws.actuators.set_tensions(a + 1, two, 1), InvalidArgument);
}

}  // namespace
