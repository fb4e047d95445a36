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
// z[0 .. 4G) -= sum_c zn[c] u[c BP .. c BP + 4G): G independent accumulators, so that the
// multiply-adds of one column do not wait for each other (one chain per row group left each
// waiting on the last: the block solve's hottest loop in the staggered scheme).
template <int G>
inline void couple(double* __restrict z, const double* __restrict zn, const double* __restrict u, int b, int BP) {
  V4 acc[G];
  for (int g = 0; g < G; ++g) acc[g] = load(z + 4 * g);
  for (int c = 0; c < b; ++c, u += BP) {
    const double zc = zn[c];
    const V4 vc = {zc, zc, zc, zc};
    for (int g = 0; g < G; ++g) acc[g] -= vc * load(u + 4 * g);
  }
  for (int g = 0; g < G; ++g) store(z + 4 * g, acc[g]);
}
}  // namespace abd_detail

// Padding: every block of columns starts at a multiple of 4 (zero columns between), and the
// solve works on unknowns stored the same way, so that every row operation is whole V4s
// (15 unknowns per node would leave 3 scalar remainders in each of them).
class AbdLu {
  static int pad4(int n) { return (n + 3) & ~3; }

 public:
  void resize(int N, int m0, int b) {
    N_ = N, m0_ = m0, b_ = b, c_ = b - m0;
    R_ = c_ + b_;
    RP_ = pad4(R_);
    BP_ = pad4(b_);
    W_ = 2 * BP_;
    a_.assign(static_cast<size_t>(N_ + 1) * R_ * W_, 0.0);
    piv_.assign(static_cast<size_t>(N_ + 1) * R_, 0);
    lt_.assign(static_cast<size_t>(N_ + 1) * b_ * RP_, 0.0);
    ut_.assign(static_cast<size_t>(N_ + 1) * b_ * BP_, 0.0);
    inv_.assign(static_cast<size_t>(N_ + 1) * b_, 0.0);
    ct_.assign(static_cast<size_t>(N_ + 1) * b_ * BP_, 0.0);
    carry_.assign(RP_, 0.0);
    z_.assign(static_cast<size_t>(N_ + 1) * BP_, 0.0);
  }

  // Block access for filling, row-major within a stage: A(j) is b x (j == 0 ? m0 : b) at the
  // left of stage j's interval rows, B(j) b x b to its right; T is mt x b (the last stage).
  double& A(int j, int r, int c) { return at(j, rows_before(j) + r, c); }
  double& B(int j, int r, int c) { return at(j, rows_before(j) + r, next(j) + c); }
  double& T(int r, int c) { return at(N_, c_ + r, c); }

  // Factor in place; false if a pivot is zero or not finite (singular Jacobian).
  bool factor() {
    using abd_detail::V4;
    for (int j = 0; j <= N_; ++j) {
      const int rows = rows_of(j), ce = elim(j), w = j == N_ ? BP_ : next(j) + BP_;
      if (j > 0) {  // carried rows of stage j - 1 (its last c rows, their part on z_j)
        const int pce = elim(j - 1), pn = next(j - 1);
        for (int r = 0; r < c_; ++r) {
          for (int c = 0; c < b_; ++c) at(j, r, c) = at(j - 1, pce + r, pn + c);
          for (int c = b_; c < W_; ++c) at(j, r, c) = 0.0;
        }
      }
      // The padding columns of the filled rows are zero (a failed factorization may have left
      // other values there).
      for (int r = rows_before(j); r < rows; ++r) {
        for (int c = ce; c < pad4(ce); ++c) at(j, r, c) = 0.0;
        if (j < N_)
          for (int c = next(j) + b_; c < w; ++c) at(j, r, c) = 0.0;
      }
      int* piv = &piv_[static_cast<size_t>(j) * R_];
      // Blocked by panels of 4 columns (as LAPACK's getrf): the panel is eliminated column by
      // column (whole rows swapped, multipliers kept in place), then the trailing columns get
      // one rank-4 update per row: one load and store of each entry per panel, not per column.
      for (int k0 = 0; k0 < ce; k0 += 4) {
        const int ke = std::min(k0 + 4, ce), kt = pad4(ke);  // trailing columns from kt
        for (int k = k0; k < ke; ++k) {
          int p = k;
          const double* col = &at(j, k, k);
          double best = std::fabs(*col);
          for (int r = k + 1; r < rows; ++r) {  // branch-free: the winner is unpredictable
            const double v = std::fabs(col[(r - k) * W_]);
            const bool gt = v > best;
            best = gt ? v : best;
            p = gt ? r : p;
          }
          if (!(best > 0) || !std::isfinite(best)) return false;
          piv[k] = p;
          if (p != k) {
            double *a = &at(j, k, 0), *b = &at(j, p, 0);
            for (int c = 0; c < w; c += 4) {
              const V4 t = abd_detail::load(a + c);
              abd_detail::store(a + c, abd_detail::load(b + c));
              abd_detail::store(b + c, t);
            }
          }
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
          for (int q = k + 1; q < ke; ++q) abd_detail::axpy_neg(&at(j, q, 0), at(j, q, k), &at(j, k, 0), kt, w);
        // Rank-(ke - k0) update of the rows below the panel (absent multipliers are zero).
        const double* u0 = &at(j, k0, 0);
        const double* u1 = ke - k0 > 1 ? &at(j, k0 + 1, 0) : u0;
        const double* u2 = ke - k0 > 2 ? &at(j, k0 + 2, 0) : u0;
        const double* u3 = ke - k0 > 3 ? &at(j, k0 + 3, 0) : u0;
        for (int r = ke; r < rows; ++r) {
          double* __restrict rr = &at(j, r, 0);
          const double l0 = rr[k0], l1 = ke - k0 > 1 ? rr[k0 + 1] : 0.0;
          const double l2 = ke - k0 > 2 ? rr[k0 + 2] : 0.0, l3 = ke - k0 > 3 ? rr[k0 + 3] : 0.0;
          const V4 v0 = {l0, l0, l0, l0}, v1 = {l1, l1, l1, l1}, v2 = {l2, l2, l2, l2}, v3 = {l3, l3, l3, l3};
          for (int c = kt; c < w; c += 4)
            abd_detail::store(rr + c, abd_detail::load(rr + c) - v0 * abd_detail::load(u0 + c) -
                                          v1 * abd_detail::load(u1 + c) - v2 * abd_detail::load(u2 + c) -
                                          v3 * abd_detail::load(u3 + c));
        }
      }
      // L below the diagonal (rows in their final order: solve() swaps first) and U above it,
      // by column, zero elsewhere, and 1 / U(k, k): solve() runs whole V4s over them.
      for (int k = 0; k < ce; ++k) {
        double* lk = lcol(j, k);
        const double* a = &at(j, k + 1, k);
        for (int r = k + 1; r < rows; ++r, a += W_) lk[r] = *a;
        double* uk = ucol(j, k);
        a = &at(j, 0, k);
        for (int r = 0; r < k; ++r, a += W_) uk[r] = *a;
        inv_[static_cast<size_t>(j) * b_ + k] = 1.0 / *a;
      }
      if (j < N_)  // the pivot rows' coupling to z_j+1, by column
        for (int c = 0; c < b_; ++c) {
          double* uc = ccol(j, c);
          for (int k = 0; k < ce; ++k) uc[k] = at(j, k, next(j) + c);
        }
    }
    return true;
  }

  // Solve in place: x (m0 + b N values) holds the right-hand side stacked as the rows are
  // (interval 0 .. N-1, then the end rows) and returns z_0, z_1, .., z_N stacked.
  void solve(double* x) const {
    double* s = carry_.data();
    for (int j = 0; j <= N_; ++j) {
      const int rows = rows_of(j), ce = elim(j), rp = pad4(rows);
      // s: the c values carried from stage j - 1 (moved to the front), then this stage's rows,
      // then zeros to a whole V4.
      const int own = j == 0 ? 0 : c_;
      if (j > 0)
        for (int r = 0; r < c_; ++r) s[r] = s[elim(j - 1) + r];
      const int n_own = j == N_ ? m0_ : b_;
      for (int r = 0; r < n_own; ++r) s[own + r] = x[b_ * j + r];
      for (int r = rows; r < rp; ++r) s[r] = 0.0;
      const int* piv = &piv_[static_cast<size_t>(j) * R_];
      for (int k = 0; k < ce; ++k)
        if (piv[k] != k) std::swap(s[k], s[piv[k]]);
      // By panels of 4 columns: the panel's own triangle in scalars, then one rank-4 update of
      // the rows below it (one load and store of each row per panel, no serial chain in it).
      for (int k0 = 0; k0 < ce; k0 += 4) {
        const int ke = std::min(k0 + 4, ce), np = ke - k0, kt = pad4(ke);
        const double* l0 = lcol(j, k0);
        const double* l1 = np > 1 ? lcol(j, k0 + 1) : l0;
        const double* l2 = np > 2 ? lcol(j, k0 + 2) : l0;
        const double* l3 = np > 3 ? lcol(j, k0 + 3) : l0;
        // The panel's unit lower triangle in registers (absent unknowns are zero).
        const double s0 = s[k0];
        const double s1 = np > 1 ? s[k0 + 1] - l0[k0 + 1] * s0 : 0.0;
        const double s2 = np > 2 ? s[k0 + 2] - l0[k0 + 2] * s0 - l1[k0 + 2] * s1 : 0.0;
        const double s3 = np > 3 ? s[k0 + 3] - l0[k0 + 3] * s0 - l1[k0 + 3] * s1 - l2[k0 + 3] * s2 : 0.0;
        if (np > 1) s[k0 + 1] = s1;
        if (np > 2) s[k0 + 2] = s2;
        if (np > 3) s[k0 + 3] = s3;
        for (int r = ke; r < std::min(kt, rp); ++r) s[r] -= l0[r] * s0 + l1[r] * s1 + l2[r] * s2 + l3[r] * s3;
        using abd_detail::V4;
        const V4 v0 = {s0, s0, s0, s0}, v1 = {s1, s1, s1, s1}, v2 = {s2, s2, s2, s2}, v3 = {s3, s3, s3, s3};
        for (int r = kt; r < rp; r += 4)
          abd_detail::store(s + r, abd_detail::load(s + r) - v0 * abd_detail::load(l0 + r) - v1 * abd_detail::load(l1 + r) -
                                       v2 * abd_detail::load(l2 + r) - v3 * abd_detail::load(l3 + r));
      }
      double* g = zblock(j);
      for (int k = 0; k < ce; ++k) g[k] = s[k];
    }
    // Backward: the last stage is square; stage j's pivot rows couple z_j to z_j+1. The
    // coupling is subtracted first (independent rows), then the triangle by columns, so the
    // serial chain is one multiply per unknown rather than a dot product and a division.
    for (int j = N_; j >= 0; --j) {
      const int ce = elim(j);
      double* z = zblock(j);
      if (j < N_) {  // z_j -= U_j,j+1 z_j+1 by columns, every row group's V4 chain at once
        const double* zn = zblock(j + 1);
        const double* u = ccol(j, 0);
        switch ((ce + 3) / 4) {
          case 1: abd_detail::couple<1>(z, zn, u, b_, BP_); break;
          case 2: abd_detail::couple<2>(z, zn, u, b_, BP_); break;
          case 3: abd_detail::couple<3>(z, zn, u, b_, BP_); break;
          case 4: abd_detail::couple<4>(z, zn, u, b_, BP_); break;
          case 5: abd_detail::couple<5>(z, zn, u, b_, BP_); break;
          default:  // wider blocks than the solvers use: groups of 4 rows one after another
            for (int r = 0; r < ce; r += 4) abd_detail::couple<1>(z + r, zn, u + r, b_, BP_);
        }
      }
      // The triangle by panels of 4 columns from the last: the panel in scalars, then one
      // rank-4 update of the unknowns above it.
      const double* inv = &inv_[static_cast<size_t>(j) * b_];
      for (int k1 = ce; k1 > 0;) {
        const int k0 = (k1 - 1) & ~3, np = k1 - k0;
        const double* u0 = ucol(j, k0);
        const double* u1 = np > 1 ? ucol(j, k0 + 1) : u0;
        const double* u2 = np > 2 ? ucol(j, k0 + 2) : u0;
        const double* u3 = np > 3 ? ucol(j, k0 + 3) : u0;
        const double* iv = inv + k0;
        // The panel's upper triangle in registers, from its last unknown (absent ones are zero).
        const double z3 = np > 3 ? z[k0 + 3] * iv[3] : 0.0;
        const double z2 = np > 2 ? (z[k0 + 2] - u3[k0 + 2] * z3) * iv[2] : 0.0;
        const double z1 = np > 1 ? (z[k0 + 1] - u3[k0 + 1] * z3 - u2[k0 + 1] * z2) * iv[1] : 0.0;
        const double z0 = (z[k0] - u3[k0] * z3 - u2[k0] * z2 - u1[k0] * z1) * iv[0];
        z[k0] = z0;
        if (np > 1) z[k0 + 1] = z1;
        if (np > 2) z[k0 + 2] = z2;
        if (np > 3) z[k0 + 3] = z3;
        using abd_detail::V4;
        const V4 v0 = {z0, z0, z0, z0}, v1 = {z1, z1, z1, z1}, v2 = {z2, z2, z2, z2}, v3 = {z3, z3, z3, z3};
        for (int r = 0; r < k0; r += 4)
          abd_detail::store(z + r, abd_detail::load(z + r) - v0 * abd_detail::load(u0 + r) - v1 * abd_detail::load(u1 + r) -
                                       v2 * abd_detail::load(u2 + r) - v3 * abd_detail::load(u3 + r));
        k1 = k0;
      }
    }
    for (int j = 0; j <= N_; ++j) {
      const double* z = zblock(j);
      double* out = x + z_offset(j);
      for (int k = 0; k < elim(j); ++k) out[k] = z[k];
    }
  }

  int size() const { return m0_ + b_ * N_; }

 private:
  int cols(int j) const { return j == 0 ? m0_ : b_; }
  int elim(int j) const { return j == 0 ? m0_ : b_; }            // columns stage j eliminates
  int next(int j) const { return pad4(elim(j)); }                 // first column of z_j+1
  int rows_of(int j) const { return j == 0 ? b_ : j == N_ ? b_ : R_; }
  int rows_before(int j) const { return j == 0 ? 0 : c_; }
  int z_offset(int j) const { return j == 0 ? 0 : b_ * j - c_; }
  double& at(int j, int r, int c) { return a_[(static_cast<size_t>(j) * R_ + r) * W_ + c]; }
  const double& at(int j, int r, int c) const { return a_[(static_cast<size_t>(j) * R_ + r) * W_ + c]; }
  double* lcol(int j, int k) { return &lt_[(static_cast<size_t>(j) * b_ + k) * RP_]; }
  const double* lcol(int j, int k) const { return &lt_[(static_cast<size_t>(j) * b_ + k) * RP_]; }
  double* ucol(int j, int k) { return &ut_[(static_cast<size_t>(j) * b_ + k) * BP_]; }
  const double* ucol(int j, int k) const { return &ut_[(static_cast<size_t>(j) * b_ + k) * BP_]; }
  double* ccol(int j, int c) { return &ct_[(static_cast<size_t>(j) * b_ + c) * BP_]; }
  const double* ccol(int j, int c) const { return &ct_[(static_cast<size_t>(j) * b_ + c) * BP_]; }
  double* zblock(int j) const { return &z_[static_cast<size_t>(j) * BP_]; }
  int N_ = 0, m0_ = 0, b_ = 0, c_ = 0, R_ = 0, RP_ = 0, BP_ = 0, W_ = 0;
  std::vector<double> a_;      // stage matrices, rows of W_ = 2 BP_ (z_j, then z_j+1)
  std::vector<double> lt_, ut_, inv_;  // their L and U by column, zero-padded, 1 / U(k, k)
  std::vector<double> ct_;             // the pivot rows' coupling to z_j+1, by column
  std::vector<int> piv_;
  mutable std::vector<double> carry_, z_;  // solve(): a stage's rows; the unknowns, padded
};

}  // namespace softarm
