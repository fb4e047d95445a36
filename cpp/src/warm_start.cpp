#include "softarm/warm_start.hpp"

#include <Eigen/QR>
#include <cmath>

namespace softarm {

void WarmStart::restart(const Vec6& x) {
  last_ = x;
  hist_[0] = x;
  head_ = 1;
  count_ = 1;
  best_ = 0;
  next_set_ = false;
  for (bool& h : have_) h = false;
}

void WarmStart::set_next(const Vec6& x) {
  next_ = x;
  next_set_ = true;
}

bool WarmStart::linear_prediction(Vec6& out) const {
  if (count_ < kHistory) return false;
  // Rows: d_k (one per component and step of the window); columns: d_k-1 .. d_k-kOrder.
  Eigen::Matrix<double, 6 * kWindow, kOrder> A;
  Eigen::Matrix<double, 6 * kWindow, 1> b;
  auto d = [&](int i) { return back(i) - back(i + 1); };  // d_n-i, i = 0 the newest difference
  for (int w = 0; w < kWindow; ++w) {
    b.segment<6>(6 * w) = d(w);
    for (int i = 0; i < kOrder; ++i) A.block<6, 1>(6 * w, i) = d(w + 1 + i);
  }
  const double scale = b.lpNorm<Eigen::Infinity>();
  if (!(scale > 0)) return false;  // at rest: nothing to fit
  const Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 6 * kWindow, kOrder>> qr(A);
  const Eigen::Matrix<double, kOrder, 1> a = qr.solve(b);
  Vec6 next = Vec6::Zero();
  for (int i = 0; i < kOrder; ++i) next += a[i] * d(i);
  out = back(0) + next;
  return out.allFinite();
}

WarmStart::Vec6 WarmStart::guess() {
  if (next_set_) {  // the caller knows better: no candidates to form or score this step
    next_set_ = false;
    choice_ = -1;
    for (bool& h : have_) h = false;
    return next_;
  }
  have_[0] = true;
  cand_[0] = last_;
  have_[1] = count_ >= 3;
  if (have_[1]) cand_[1] = 3.0 * (back(0) - back(1)) + back(2);
  have_[2] = linear_prediction(cand_[2]);
  choice_ = have_[best_] ? best_ : 0;
  return cand_[choice_];
}

WarmStart::Vec6 WarmStart::next_or_last() {
  if (!next_set_) return last_;
  next_set_ = false;
  return next_;
}

void WarmStart::accept(const Vec6& x) {
  double err_best = INFINITY;
  for (int i = 0; i < kCandidates; ++i) {
    if (!have_[i]) continue;
    const double e = (x - cand_[i]).lpNorm<Eigen::Infinity>();
    if (e < err_best) err_best = e, best_ = i;
  }
  hist_[head_] = x;
  head_ = (head_ + 1) % kHistory;
  if (count_ < kHistory) count_++;
  last_ = x;
  for (bool& h : have_) h = false;
}

}  // namespace softarm
