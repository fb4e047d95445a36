// Initial guess of a time step's shooting unknowns x = (n(0)/F_c, m(0)/M_c) from the solutions
// of the previous steps (Algorithm 4 warm-starts from the last step).
//
// Single shooting amplifies an error of x by about exp(k L) (k L ~ 9 for the steel cantilever at
// dt = 2 ms), so the guess decides how many Newton iterations a step takes. Three candidates are
// formed; the one that predicted the last step best is used:
//   0: the last solution;
//   1: its quadratic extrapolation, 3 x_n - 3 x_n-1 + x_n-2;
//   2: linear prediction: the step-to-step differences d_k = x_k - x_k-1 of a linear, time-
//      invariant rod share one characteristic polynomial, so d_k = sum_i a_i d_k-i with the same
//      kOrder coefficients for all six components, fitted by least squares over the last
//      kWindow steps. Where the rod rings in several modes this predicts about 70x better than
//      the quadratic (measured on the steel cantilever, docs/cosserat.md "Speed").
// Fixed-size storage: no allocation per step.
#pragma once
#include "softarm/types.hpp"

namespace softarm {

class WarmStart {
 public:
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  static constexpr int kOrder = 6;
  static constexpr int kWindow = 8;
  static constexpr int kHistory = kOrder + kWindow + 1;  // solutions the fit needs
  static constexpr int kCandidates = 3;

  // Forget the history: the rod is at rest at x (after a static solve or a reset).
  void restart(const Vec6& x);
  // Use x as the next guess, once (e.g. a controller that knows the base wrench).
  void set_next(const Vec6& x);
  // The guess for the step about to be solved.
  Vec6 guess();
  // The guess of set_next if there is one (consumed), else the last solution: for static solves.
  Vec6 next_or_last();
  // The converged solution of that step: extends the history and scores the candidates.
  void accept(const Vec6& x);

  const Vec6& last() const { return last_; }
  int last_choice() const { return choice_; }  // candidate used for the last guess, -1: set_next

 private:
  const Vec6& back(int i) const { return hist_[(head_ - 1 - i + kHistory) % kHistory]; }
  bool linear_prediction(Vec6& out) const;

  Vec6 hist_[kHistory];
  int head_ = 0, count_ = 0;
  Vec6 last_ = Vec6::Zero();
  Vec6 cand_[kCandidates];
  bool have_[kCandidates] = {false, false, false};
  int best_ = 0, choice_ = 0;
  bool next_set_ = false;
  Vec6 next_ = Vec6::Zero();
};

}  // namespace softarm
