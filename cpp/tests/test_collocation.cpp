// Collocation in arc length (collocation.hpp), its block LU (abd_lu.hpp) and the solver choice
// from the shooting sensitivity estimate (solver_choice.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "../src/abd_lu.hpp"
#include "softarm/auto_solver.hpp"
#include "softarm/solver_choice.hpp"
#include "softarm/stepper.hpp"
#include "test_rods.hpp"

using namespace softarm;

TEST(AbdLu, SolvesLikeADenseLu) {
  // Random almost-block-diagonal system; against Eigen's dense LU of the same matrix.
  const int N = 7, m0 = 6, b = 18, n = m0 + b * N;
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
  EXPECT_LT((x - ref).lpNorm<Eigen::Infinity>(), 1e-9 * ref.lpNorm<Eigen::Infinity>());
}
