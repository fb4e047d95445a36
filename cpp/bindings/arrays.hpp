// NumPy arrays in and out of the bindings: the one check of arrays along the rod (one row per
// node, finite), shared by module.cpp and controller.cpp. Python checks first
// (softarm/node_arrays.py); these keep the compiled module safe on its own.
#pragma once
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <string>
#include <vector>

#include "softarm/types.hpp"

namespace softarm::bindings {

namespace nb = nanobind;

using Rows3 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Vec1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// A new NumPy array of `rows` x C doubles owned by Python; *out points at its buffer.
template <int C>
nb::ndarray<nb::numpy, double> new_array(size_t rows, std::initializer_list<size_t> shape, double** out) {
  double* buf = new double[rows * C];
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  *out = buf;
  return nb::ndarray<nb::numpy, double>(buf, shape.size(), shape.begin(), owner);
}

inline nb::ndarray<nb::numpy, double> vec_rows(const std::vector<Vec3>& a) {
  double* buf;
  auto arr = new_array<3>(a.size(), {a.size(), 3}, &buf);
  for (size_t i = 0; i < a.size(); ++i)
    for (int c = 0; c < 3; ++c) buf[3 * i + c] = a[i][c];
  return arr;
}

inline nb::ndarray<nb::numpy, double> mat_rows(const std::vector<Mat3>& a) {
  double* buf;
  auto arr = new_array<9>(a.size(), {a.size(), 3, 3}, &buf);
  for (size_t i = 0; i < a.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) buf[9 * i + 3 * r + c] = a[i](r, c);
  return arr;
}

inline nb::ndarray<nb::numpy, double> scalars(const std::vector<double>& a) {
  double* buf;
  auto arr = new_array<1>(a.size(), {a.size()}, &buf);
  for (size_t i = 0; i < a.size(); ++i) buf[i] = a[i];
  return arr;
}

// Copy an (N+1, 3) array into dst (which has N+1 rows); the error names the parameter, the
// shape allowed and the first node that is not finite.
inline void copy_rows(const char* name, const Rows3& a, std::vector<Vec3>& dst) {
  if (a.shape(0) != dst.size() || a.shape(1) != 3)
    throw InvalidArgument(std::string(name) + " must have shape (N+1, 3) = (" +
                          std::to_string(dst.size()) + ", 3), got (" + std::to_string(a.shape(0)) +
                          ", " + std::to_string(a.shape(1)) + ")");
  const double* d = a.data();
  for (size_t i = 0; i < dst.size(); ++i) {
    const Vec3 v(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    if (!v.allFinite())
      throw InvalidArgument(std::string(name) + " contains NaN or inf at node " + std::to_string(i));
    dst[i] = v;
  }
}

inline std::vector<Vec3> to_vec_rows(const char* name, const Rows3& a, size_t rows) {
  std::vector<Vec3> out(rows);
  copy_rows(name, a, out);
  return out;
}

}  // namespace softarm::bindings
