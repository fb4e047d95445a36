// C++ unit tests of the tracking controller (3.10)-(3.19).
#include <gtest/gtest.h>

#include <cmath>

#include "softarm/controller.hpp"

using namespace softarm;

namespace {

// Uniform soft rod like the hydrogel arm (E 0.6 MPa, rho 1300, r 3 mm, L 45 mm), tau 3.12 s.
RodSpec soft_rod(int N) {
  RodSpec s;
  s.length = 0.045;
  s.n_intervals = N;
  s.dim_a.assign(N + 1, 3e-3);
  s.E = 0.6e6;
  s.G = 0.2e6;
  s.rho = 1300;
  s.tau = 3.12;
  return s;
}

}  // namespace

TEST(Tracking, LiteralLawIsEquation310AtAPoint) {
  RodModel model(soft_rod(10));
  Simulator sim(model, 0.1, 0.0);
  sim.workspace().env.gravity = Vec3(0, 0, -9.81);
  TrackingController c(sim, TrackingLaw::Literal, Feedforward::Analytic);
  const int nn = model.n_nodes();
  for (int j = 0; j < nn; ++j) {
    c.reference().v[j] = Vec3(0.01 * j, -0.02, 1.1);
    c.reference().v_t[j] = Vec3(0.1, 0.2, 0.3);
    c.reference().v_tt[j] = Vec3(-1, 2, 3);
    c.reference().u[j] = Vec3(5, -3, 1.0 * j);
    c.reference().u_t[j] = Vec3(0.5, 0.1, -0.2);
    c.reference().u_tt[j] = Vec3(0.3, -0.4, 0.7);
    c.v1[j] = 0.5;
    c.p1[j] = 2.0;
    c.v2[j] = 3.0;
    c.p2[j] = 0.25;
  }
  sim.step();  // a dynamic step (c0 != 0), then the law evaluated at a chosen point
  c.begin_step(sim.time(), sim.workspace().c0);
  const Mat3 R = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  const Vec3 p(0, 0, 0.01);
  const int k = 6;  // node 3
  PointKinematics pk{k, 3 * model.ds(), 0.1, &R, &p, Vec3(0.1, 0, 0.9), Vec3(1, 2, 3), Vec3::Zero(),
                     Vec3::Zero(), Vec3(0.01, 0.02, 0.03), Vec3(-0.1, 0.2, 0.4), Vec3::Zero(), Vec3::Zero()};
  const Vec3 fk(1, 2, 3), lk(-1, 0.5, 0.25);
  Vec3 f = fk, l = lk;
  c.add(pk, fk, lk, 3, f, l);
  const SectionProps& s = sim.workspace().sec[k];
  const double rho_a = 1300 * s.area;
  const TrackingReference& r = c.reference();
  const Vec3 fa = R * (rho_a * r.v_tt[3] + 0.5 * s.b_se.cwiseProduct(r.v_t[3] - pk.vt) +
                       2.0 * s.k_se.cwiseProduct(r.v[3] - pk.v)) - fk;
  const Vec3 la = R * ((1300 * s.inertia).cwiseProduct(r.u_tt[3]) + 3.0 * s.b_bt.cwiseProduct(r.u_t[3] - pk.ut) +
                       0.25 * s.k_bt.cwiseProduct(r.u[3] - pk.u)) - lk;
  EXPECT_LT((c.f_a[3] - fa).norm(), 1e-12 * fa.norm());
  EXPECT_LT((c.l_a[3] - la).norm(), 1e-12 * la.norm());
  EXPECT_LT((f - (fk + fa)).norm(), 1e-12 * fa.norm());  // (3.4): f = f_a + f_l + f_e
}

TEST(Tracking, InverseDynamicsErrorFollowsDiscretized318) {
  // Static reference u_x = 10 (s/L) from the straight rod: each node's error must obey the
  // BDF-discretized e_tt + K'_v e_t + K'_p e = 0 (implicit Euler start, then BDF2).
  RodModel model(soft_rod(20));
  const double dt = 0.1;
  Simulator sim(model, dt, 0.0);
  sim.workspace().env.gravity = Vec3(0, 0, -9.81);
  sim.workspace().env.fluid_density = 1000;
  TrackingController c(sim);
  const int nn = model.n_nodes();
  for (int j = 0; j < nn; ++j) c.reference().u[j] = Vec3(10.0 * j / model.N(), 0, 0);
  double kv[6], kp[6];
  c.closed_loop_gains(10, kv, kp);
  EXPECT_NEAR(kp[3], 0.6e6 / 1300, 1e-9);  // K'_p = K_bt / (rho J) = E / rho (3.19)
  EXPECT_NEAR(kv[3], 3.12 * 0.6e6 / 1300, 1e-7);
  // Scalar recursion for node 10: e, e_t history.
  double e = 5.0, e1 = 5.0, et = 0.0, et1 = 0.0;
  for (int i = 0; i < 30; ++i) {
    const bool first = i == 0;
    const double c0 = first ? 1 / dt : 1.5 / dt, c1 = first ? -1 / dt : -2 / dt, c2 = first ? 0.0 : 0.5 / dt;
    const double he = c1 * e + c2 * e1, het = c1 * et + c2 * et1;
    // (c0^2 + K'_v c0 + K'_p) e_new = -(c0 he + het) - K'_v he
    const double en = (-(c0 * he + het) - kv[3] * he) / (c0 * c0 + kv[3] * c0 + kp[3]);
    const double etn = c0 * en + he;
    e1 = e;
    e = en;
    et1 = et;
    et = etn;
    sim.step();
    const double err = 5.0 - sim.workspace().cur.u[10].x();
    EXPECT_NEAR(err, e, 1e-7 * 5.0) << "step " << i;
  }
  EXPECT_LT(e, 0.5 * 5.0);  // and it decays
}

TEST(Tracking, GainsScaleWithTheSection) {
  RodModel model(soft_rod(10));
  Simulator sim(model, 0.1, 0.0);
  TrackingController c(sim);
  Vec3 a[6], b[6];
  c.gains_at(4, a[0], a[1], a[2], a[3], a[4], a[5]);
  sim.set_dim_scale(std::vector<double>(model.n_nodes(), 2.0));
  sim.step();  // sections are refreshed at the start of a step
  c.gains_at(4, b[0], b[1], b[2], b[3], b[4], b[5]);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(b[0][i] / a[0][i], 4.0, 1e-12);   // K_m1 ~ rho A
    EXPECT_NEAR(b[1][i] / a[1][i], 4.0, 1e-12);   // K_v1 ~ B_se ~ A
    EXPECT_NEAR(b[2][i] / a[2][i], 4.0, 1e-12);   // K_p1 ~ K_se ~ A
    EXPECT_NEAR(b[3][i] / a[3][i], 16.0, 1e-12);  // K_m2 ~ rho J
    EXPECT_NEAR(b[4][i] / a[4][i], 16.0, 1e-12);
    EXPECT_NEAR(b[5][i] / a[5][i], 16.0, 1e-12);
  }
}

TEST(Tracking, FailedNodesApplyNothing) {
  RodModel model(soft_rod(10));
  Simulator sim(model, 0.1, 0.0);
  sim.workspace().env.gravity = Vec3(0, 0, -9.81);
  TrackingController c(sim);
  for (int j = 0; j < model.n_nodes(); ++j) c.reference().u[j] = Vec3(0, 5.0, 0);
  c.active[4] = c.active[5] = 0.0;
  sim.step();
  EXPECT_EQ(c.f_a[4].norm() + c.l_a[4].norm() + c.f_a[5].norm() + c.l_a[5].norm(), 0.0);
  EXPECT_GT(c.l_a[7].norm(), 0.0);
}
