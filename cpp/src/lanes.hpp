// Internal: SIMD "lanes", i.e. several independent arc-length integrations advanced together,
// one per element of a GCC/Clang vector. The difference Jacobian of single shooting needs six
// integrations that differ only in n(0), m(0); run side by side they share every load of the
// per-point caches and fill the vector units that 3-vector arithmetic leaves mostly idle.
#pragma once
#include <cstdint>
#include <cstring>

#include "softarm/types.hpp"

namespace softarm::lanes {

// One Pack is one native vector register: 4 doubles with AVX2, 8 where the build enables
// AVX-512 for this code (SOFTARM_LANES, set by CMakeLists.txt). Wider generic vectors than the
// hardware has are lowered through the stack by GCC, which was measured to be 7x slower.
#ifndef SOFTARM_LANES
#define SOFTARM_LANES 4
#endif
constexpr int kWidth = SOFTARM_LANES;
typedef double V __attribute__((vector_size(kWidth * sizeof(double))));
typedef std::int64_t IV __attribute__((vector_size(kWidth * sizeof(double))));

struct Pack {
  V v;
  double get(int l) const { return v[l]; }
  void set(int l, double x) { v[l] = x; }
};
inline Pack splat(double a) {
  Pack p;
  for (int l = 0; l < kWidth; ++l) p.v[l] = a;
  return p;
}
inline Pack operator+(Pack a, const Pack& c) { return {a.v + c.v}; }
inline Pack operator-(Pack a, const Pack& c) { return {a.v - c.v}; }
inline Pack operator*(Pack a, const Pack& c) { return {a.v * c.v}; }
inline Pack& operator+=(Pack& a, const Pack& c) { return a = a + c; }
inline Pack abs(Pack a) {
  IV bits;
  std::memcpy(&bits, &a.v, sizeof a.v);
  bits &= std::int64_t(0x7fffffffffffffff);
  std::memcpy(&a.v, &bits, sizeof a.v);
  return a;
}

// A 3-vector per lane.
struct P3 {
  Pack x, y, z;
};
inline P3 load3(const Pack* a) { return {a[0], a[1], a[2]}; }
inline void store3(Pack* a, const P3& v) { a[0] = v.x, a[1] = v.y, a[2] = v.z; }
inline P3 bcast(const Vec3& v) { return {splat(v.x()), splat(v.y()), splat(v.z())}; }
inline P3 operator+(const P3& a, const P3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline P3 operator-(const P3& a, const P3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline P3 operator+(const P3& a, const Vec3& b) { return {a.x + splat(b.x()), a.y + splat(b.y()), a.z + splat(b.z())}; }
inline P3 operator-(const P3& a, const Vec3& b) { return {a.x - splat(b.x()), a.y - splat(b.y()), a.z - splat(b.z())}; }
inline P3 operator*(double s, const P3& a) {
  const Pack v = splat(s);
  return {v * a.x, v * a.y, v * a.z};
}
inline P3 operator*(const Pack& s, const P3& a) { return {s * a.x, s * a.y, s * a.z}; }
inline P3 operator/(const P3& a, double s) { return (1.0 / s) * a; }
// Component-wise product with a per-point constant (a diagonal matrix).
inline P3 cmul(const Vec3& d, const P3& a) { return {splat(d.x()) * a.x, splat(d.y()) * a.y, splat(d.z()) * a.z}; }
inline P3 cmul(const P3& d, const P3& a) { return {d.x * a.x, d.y * a.y, d.z * a.z}; }
inline P3 cross(const P3& a, const P3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline Pack dot(const P3& a, const P3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// A rotation matrix per lane, by columns (the State layout is column-major).
struct M3 {
  P3 c0, c1, c2;
};
inline P3 operator*(const M3& R, const P3& v) { return v.x * R.c0 + v.y * R.c1 + v.z * R.c2; }
inline P3 operator*(const M3& R, const Vec3& v) { return splat(v.x()) * R.c0 + splat(v.y()) * R.c1 + splat(v.z()) * R.c2; }
inline P3 transpose_times(const M3& R, const P3& v) { return {dot(R.c0, v), dot(R.c1, v), dot(R.c2, v)}; }
// A constant matrix times a lane vector.
inline P3 times(const Mat3& C, const P3& v) {
  auto row = [&](int i) { return splat(C(i, 0)) * v.x + splat(C(i, 1)) * v.y + splat(C(i, 2)) * v.z; };
  return {row(0), row(1), row(2)};
}

inline Vec3 lane(const P3& a, int l) { return Vec3(a.x.get(l), a.y.get(l), a.z.get(l)); }
inline void set_lane(P3& a, int l, const Vec3& v) { a.x.set(l, v.x()), a.y.set(l, v.y()), a.z.set(l, v.z()); }
inline Mat3 lane(const M3& R, int l) {
  Mat3 m;
  m.col(0) = lane(R.c0, l);
  m.col(1) = lane(R.c1, l);
  m.col(2) = lane(R.c2, l);
  return m;
}

// Arc-length state of every lane, laid out as State (p, R by columns, n, m, q, w).
using PackState = Pack[kStateSize];

}  // namespace softarm::lanes
