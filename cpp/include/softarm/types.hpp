// Small fixed-size types shared by the core. Column vectors, SI units throughout.
#pragma once
#include <Eigen/Dense>
#include <stdexcept>
#include <string>

namespace softarm {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Arc-length state: p(3), R(9, column-major), n(3), m(3), q(3), w(3).
constexpr int kStateSize = 24;
using State = Eigen::Matrix<double, kStateSize, 1>;

inline Mat3 hat(const Vec3& a) {
  Mat3 h;
  h << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return h;
}

// Thrown for invalid model or call parameters; the message names the parameter.
struct InvalidArgument : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

// Thrown when the boundary-value solver does not converge. Carries what Python exposes as
// attributes of softarm.ConvergenceError: the scaled residual, the time of the failed solve, the
// iterations, the solver that failed and advice that follows from the case (convergence_advice.hpp).
struct ConvergenceError : std::runtime_error {
  double residual;
  double t = 0.0;           // simulator time [s] when the failed solve started (state unchanged)
  int iterations = 0;       // nonlinear iterations of the failed solve
  int flag = 0;             // solver status (SolveReport::flag)
  std::string solver;       // the boundary solver that failed ("auto", "shooting", ...)
  std::string advice;       // what may help, derived from the case
  ConvergenceError(const std::string& what, double res) : std::runtime_error(what), residual(res) {}
};

}  // namespace softarm
