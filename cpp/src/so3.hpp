// Internal: small rotation helpers shared by the multiple-shooting and collocation solvers.
#pragma once
#include <cmath>

#include "softarm/types.hpp"

namespace softarm::so3 {

inline Mat3 exp(const Vec3& th) {  // Rodrigues' formula
  const double a = th.norm();
  const Mat3 K = hat(th);
  if (a < 1e-12) return Mat3::Identity() + K;
  return Mat3::Identity() + (std::sin(a) / a) * K + ((1 - std::cos(a)) / (a * a)) * K * K;
}

inline Vec3 vee_skew(const Mat3& A) {  // 0.5 vee(A - A^T): small-angle rotation error
  return 0.5 * Vec3(A(2, 1) - A(1, 2), A(0, 2) - A(2, 0), A(1, 0) - A(0, 1));
}

inline Mat3 orthonormalize(Mat3 R) {  // Bjorck's iteration towards the nearest rotation
  for (int i = 0; i < 3; ++i) R = R * (1.5 * Mat3::Identity() - 0.5 * R.transpose() * R);
  return R;
}

// The Cayley map cay(a) = (I - a^/2)^-1 (I + a^/2) = I + 4 / (4 + |a|^2) (a^ + a^ a^ / 2): a
// rotation without trigonometric functions, second-order accurate as exp(a^).
inline Mat3 cay(const Vec3& a) {
  const Mat3 K = hat(a);
  return Mat3::Identity() + (4.0 / (4.0 + a.squaredNorm())) * (K + 0.5 * K * K);
}

// Inverse of the Cayley map cay(a) = (I - a^/2)^-1 (I + a^/2): a = 2 vee(E - E^T) / (1 + tr E).
inline Vec3 cayley_log(const Mat3& E) {
  const Vec3 s(E(2, 1) - E(1, 2), E(0, 2) - E(2, 0), E(1, 0) - E(0, 1));
  return (2.0 / (1.0 + E.trace())) * s;
}

}  // namespace softarm::so3
