// Internal: LU factorization with partial pivoting of the almost-block-diagonal matrix of a
// collocation in arc length (one block row per interval, plus the free-end conditions):
//
//   [ A_0  B_0                 ]   z_0 (m0 unknowns: the base wrench n(0), m(0))
//   [      A_1  B_1            ]   z_1 .. z_N (b unknowns per node)
//   [           ...  ...       ]
//   [           A_N-1  B_N-1   ]   b rows per interval
//   [                  T       ]   mt rows at the free end, m0 + mt = b
//
// Eliminated block column by block column (the ordering of de Boor and Weiss's SOLVEBLOK):
// stage 0 eliminates z_0 from the b rows of interval 0 and carries c = b - m0 rows on z_1;
// stage j eliminates z_j from those c rows and the b rows of interval j (pivoting over all
// c + b of them) and carries c rows on z_j+1; the last stage solves the c carried rows and T.
// Row pivoting over the whole stage keeps the elimination stable where forward elimination
// (single shooting) amplifies errors like exp(lambda L). Storage is allocated by resize() only;
// factor() and solve() do not allocate. Work: about 2 (c + b) b (2 b) flops per node to factor,
// 4 (c + b) b per node to solve.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

namespace softarm {

namespace abd_detail {
// Four doubles in one AVX2 register, loaded and stored unaligned (rows start anywhere).
typedef double V4 __attribute__((vector_size(32), aligned(8)));
inline V4 load(const double* p) { return *reinterpret_cast<const V4*>(p); }
inline void store(double* p, V4 v) { *reinterpret_cast<V4*>(p) = v; }
// a[c] -= l * b[c] for c in [c0, c1): vectors, then the remainder.
inline void axpy_neg(double* __restrict a, double l, const double* __restrict b, int c0, int c1) {
  int c = c0;
  const V4 lv = {l, l, l, l};
  for (; c + 4 <= c1; c += 4) store(a + c, load(a + c) - lv * load(b + c));
  for (; c < c1; ++c) a[c] -= l * b[c];
}
// sum_c a[c] b[c] over [0, n) with four partial sums.
inline double dot(const double* a, const double* b, int n) {
  V4 acc = {0, 0, 0, 0};
  int c = 0;
  for (; c + 4 <= n; c += 4) acc += load(a + c) * load(b + c);
  double v = (acc[0] + acc[2]) + (acc[1] + acc[3]);
  for (; c < n; ++c) v += a[c] * b[c];
  return v;
}
}  // namespace abd_detail

class AbdLu {
 public:
  void resize(int N, int m0, int b) {
    N_ = N, m0_ = m0, b_ = b, c_ = b - m0;
    R_ = c_ + b_;
    W_ = 2 * b_;
    a_.assign(static_cast<size_t>(N_ + 1) * R_ * W_, 0.0);
    piv_.assign(static_cast<size_t>(N_ + 1) * R_, 0);
    lt_.assign(static_cast<size_t>(N_ + 1) * b_ * R_, 0.0);
    carry_.assign(R_, 0.0);
  }

  // Block access for filling, row-major within a stage: A(j) is b x (j == 0 ? m0 : b) at the
  // left of stage j's interval rows, B(j) b x b to its right; T is mt x b (the last stage).
  double& A(int j, int r, int c) { return at(j, rows_before(j) + r, c); }
  double& B(int j, int r, int c) { return at(j, rows_before(j) + r, cols(j) + c); }
  double& T(int r, int c) { return at(N_, c_ + r, c); }

  // Factor in place; false if a pivot is zero or not finite (singular Jacobian).
  bool factor() {
    for (int j = 0; j <= N_; ++j) {
      const int rows = rows_of(j), ce = elim(j), w = j == N_ ? b_ : ce + b_;
      if (j > 0) {  // carried rows of stage j - 1 (its last c rows, their part on z_j)
        const int pce = elim(j - 1);
        for (int r = 0; r < c_; ++r) {
          for (int c = 0; c < b_; ++c) at(j, r, c) = at(j - 1, pce + r, pce + c);
          for (int c = b_; c < W_; ++c) at(j, r, c) = 0.0;
        }
      }
      int* piv = &piv_[static_cast<size_t>(j) * R_];
      // Blocked by panels of 4 columns (as LAPACK's getrf): the panel is eliminated column by
      // column (whole rows swapped, multipliers kept in place), then the trailing columns get
      // one rank-4 update per row: one load and store of each entry per panel, not per column.
      for (int k0 = 0; k0 < ce; k0 += 4) {
        const int ke = std::min(k0 + 4, ce);
        for (int k = k0; k < ke; ++k) {
          int p = k;
          const double* col = &at(j, k, k);
          double best = std::fabs(*col);
          for (int r = k + 1; r < rows; ++r)
            if (std::fabs(col[(r - k) * W_]) > best) best = std::fabs(col[(r - k) * W_]), p = r;
          if (!(best > 0) || !std::isfinite(best)) return false;
          piv[k] = p;
          if (p != k)
            for (int c = 0; c < w; ++c) std::swap(at(j, k, c), at(j, p, c));
          const double* rk = &at(j, k, 0);
          const double inv = 1.0 / rk[k];
          const int n = ke - k - 1;  // panel columns right of k: 0 to 3
          const double u1 = n > 0 ? rk[k + 1] : 0, u2 = n > 1 ? rk[k + 2] : 0, u3 = n > 2 ? rk[k + 3] : 0;
          double* rr = &at(j, k + 1, 0);
          for (int r = k + 1; r < rows; ++r, rr += W_) {
            const double l = rr[k] *= inv;
            if (n > 0) rr[k + 1] -= l * u1;
            if (n > 1) rr[k + 2] -= l * u2;
            if (n > 2) rr[k + 3] -= l * u3;
          }
        }
        // U of the panel's rows on the trailing columns (unit lower triangle of the panel).
        for (int k = k0; k < ke; ++k)
          for (int q = k + 1; q < ke; ++q) abd_detail::axpy_neg(&at(j, q, 0), at(j, q, k), &at(j, k, 0), ke, w);
        // Rank-(ke - k0) update of the rows below the panel.
        const double* u0 = &at(j, k0, 0);
        if (ke - k0 == 4) {
          using abd_detail::V4;
          const double *u1 = &at(j, k0 + 1, 0), *u2 = &at(j, k0 + 2, 0), *u3 = &at(j, k0 + 3, 0);
          for (int r = ke; r < rows; ++r) {
            double* __restrict rr = &at(j, r, 0);
            const double l0 = rr[k0], l1 = rr[k0 + 1], l2 = rr[k0 + 2], l3 = rr[k0 + 3];
            const V4 v0 = {l0, l0, l0, l0}, v1 = {l1, l1, l1, l1}, v2 = {l2, l2, l2, l2}, v3 = {l3, l3, l3, l3};
            int c = ke;
            for (; c + 4 <= w; c += 4)
              abd_detail::store(rr + c, abd_detail::load(rr + c) - v0 * abd_detail::load(u0 + c) -
                                            v1 * abd_detail::load(u1 + c) - v2 * abd_detail::load(u2 + c) -
                                            v3 * abd_detail::load(u3 + c));
            for (; c < w; ++c) rr[c] -= l0 * u0[c] + l1 * u1[c] + l2 * u2[c] + l3 * u3[c];
          }
        } else {
          for (int r = ke; r < rows; ++r) {
            double* rr = &at(j, r, 0);
            for (int q = k0; q < ke; ++q) abd_detail::axpy_neg(rr, rr[q], &at(j, q, 0), ke, w);
          }
        }
      }
      // L below the diagonal (rows in their final order: solve() swaps first), by column.
      for (int k = 0; k < ce; ++k) {
        double* lk = lcol(j, k);
        const double* a = &at(j, k + 1, k);
        for (int r = k + 1; r < rows; ++r, a += W_) lk[r] = *a;
      }
      // U above the diagonal of the eliminated columns, by column, and 1 / U(k, k), for solve().
      for (int k = 0; k < ce; ++k) {
        double* lk = lcol(j, k);
        const double* a = &at(j, 0, k);
        for (int r = 0; r < k; ++r, a += W_) lk[r] = *a;
        lk[k] = 1.0 / *a;
      }
    }
    return true;
  }

  // Solve in place: x (m0 + b N values) holds the right-hand side stacked as the rows are
  // (interval 0 .. N-1, then the end rows) and returns z_0, z_1, .., z_N stacked. z_j starts
  // at b j - c (z_0 at 0): behind interval j's rows, which are read before it is written.
  void solve(double* x) const {
    double* s = carry_.data();
    for (int j = 0; j <= N_; ++j) {
      const int rows = rows_of(j), ce = elim(j);
      // s: the c values carried from stage j - 1 (moved to the front), then this stage's rows.
      const int own = j == 0 ? 0 : c_;
      if (j > 0)
        for (int r = 0; r < c_; ++r) s[r] = s[elim(j - 1) + r];
      const int n_own = j == N_ ? m0_ : b_;
      for (int r = 0; r < n_own; ++r) s[own + r] = x[b_ * j + r];
      const int* piv = &piv_[static_cast<size_t>(j) * R_];
      for (int k = 0; k < ce; ++k)
        if (piv[k] != k) std::swap(s[k], s[piv[k]]);
      for (int k = 0; k < ce; ++k) {
        const double sk = s[k];
        const double* lk = lcol(j, k);
        if (sk != 0.0) abd_detail::axpy_neg(s, sk, lk, k + 1, rows);
      }
      double* g = x + z_offset(j);
      for (int k = 0; k < ce; ++k) g[k] = s[k];
    }
    // Backward: the last stage is square; stage j's pivot rows couple z_j to z_j+1. The
    // coupling is subtracted first (independent rows), then the triangle by columns, so the
    // serial chain is one multiply per unknown rather than a dot product and a division.
    for (int j = N_; j >= 0; --j) {
      const int ce = elim(j);
      double* z = x + z_offset(j);
      if (j < N_) {
        const double* zn = x + z_offset(j + 1);
        for (int k = 0; k < ce; ++k) {
          z[k] -= abd_detail::dot(&at(j, k, ce), zn, b_);
        }
      }
      for (int k = ce - 1; k >= 0; --k) {
        const double* uk = lcol(j, k);
        const double zk = z[k] * uk[k];
        z[k] = zk;
        abd_detail::axpy_neg(z, zk, uk, 0, k);
      }
    }
  }

  int size() const { return m0_ + b_ * N_; }

 private:
  int cols(int j) const { return j == 0 ? m0_ : b_; }
  int elim(int j) const { return j == 0 ? m0_ : b_; }            // columns stage j eliminates
  int rows_of(int j) const { return j == 0 ? b_ : j == N_ ? b_ : R_; }
  int rows_before(int j) const { return j == 0 ? 0 : c_; }
  int z_offset(int j) const { return j == 0 ? 0 : b_ * j - c_; }
  double& at(int j, int r, int c) { return a_[(static_cast<size_t>(j) * R_ + r) * W_ + c]; }
  const double& at(int j, int r, int c) const { return a_[(static_cast<size_t>(j) * R_ + r) * W_ + c]; }
  double* lcol(int j, int k) { return &lt_[(static_cast<size_t>(j) * b_ + k) * R_]; }
  const double* lcol(int j, int k) const { return &lt_[(static_cast<size_t>(j) * b_ + k) * R_]; }
  int N_ = 0, m0_ = 0, b_ = 0, c_ = 0, R_ = 0, W_ = 0;
  std::vector<double> a_, lt_;  // stage matrices; their eliminated columns again, by column
  std::vector<int> piv_;
  mutable std::vector<double> carry_;
};

}  // namespace softarm
