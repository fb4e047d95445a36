#include "softarm/rod_model.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace softarm {
namespace {

void require(bool ok, const std::string& msg) {
  if (!ok) throw InvalidArgument(msg);
}

bool finite3(const Vec3& v) { return v.allFinite(); }

template <class T>
std::vector<T> to_points(const std::vector<T>& nodes) {
  // Midpoint values by linear interpolation between neighbouring nodes.
  std::vector<T> pts(2 * nodes.size() - 1);
  for (size_t j = 0; j < nodes.size(); ++j) pts[2 * j] = nodes[j];
  for (size_t j = 0; j + 1 < nodes.size(); ++j) pts[2 * j + 1] = 0.5 * (nodes[j] + nodes[j + 1]);
  return pts;
}

}  // namespace

double default_shear_coefficient(SectionShape shape, double nu) {
  nu = std::min(0.5, std::max(-0.99, nu));
  if (shape == SectionShape::Circular) return 6.0 * (1 + nu) * (1 + nu) / (7 + 12 * nu + 4 * nu * nu);
  return 10.0 * (1 + nu) / (12 + 11 * nu);
}

RodModel::RodModel(const RodSpec& s) : spec_(s) {
  require(std::isfinite(s.length) && s.length > 0, "length must be a positive finite number [m]");
  // Below 4 RK4 intervals even the elastica at alpha = 10 misses its tip by > 0.3 % of L (rod.py).
  require(s.n_intervals >= 4, "N (number of intervals, ds = L/N) must be >= 4");
  const size_t nn = static_cast<size_t>(s.n_intervals) + 1;
  require(std::isfinite(s.E) && s.E > 0, "E (Young's modulus) must be positive [Pa]");
  require(std::isfinite(s.G) && s.G > 0, "G (shear modulus) must be positive [Pa]");
  require(std::isfinite(s.rho) && s.rho > 0, "rho (density) must be positive [kg/m^3]");
  require(std::isfinite(s.tau) && s.tau >= 0, "tau (damping time) must be >= 0 [s]");
  require(std::isfinite(s.shear_coefficient) && s.shear_coefficient >= 0,
          "shear_coefficient must be > 0 (0 chooses the default from the section and E/G)");
  kappa_ = s.shear_coefficient > 0 ? s.shear_coefficient
                                   : default_shear_coefficient(s.shape, s.E / (2.0 * s.G) - 1.0);
  {
    std::ostringstream m;
    m << "section dimension array must have N+1 = " << nn << " entries, got " << s.dim_a.size();
    require(s.dim_a.size() == nn, m.str());
  }
  for (double a : s.dim_a) require(std::isfinite(a) && a > 0, "section radius/width must be positive [m]");
  if (s.shape == SectionShape::Rectangular) {
    require(s.dim_b.size() == nn, "rectangular section needs N+1 heights");
    for (double b : s.dim_b) require(std::isfinite(b) && b > 0, "section height must be positive [m]");
  }
  require(s.b_se.empty() == s.b_bt.empty(), "explicit damping needs both b_se and b_bt");
  if (!s.b_se.empty()) {
    require(s.b_se.size() == nn && s.b_bt.size() == nn, "explicit damping arrays must have N+1 rows");
    for (size_t j = 0; j < nn; ++j)
      require(finite3(s.b_se[j]) && finite3(s.b_bt[j]) && (s.b_se[j].array() >= 0).all() &&
                  (s.b_bt[j].array() >= 0).all(),
              "damping diagonals must be finite and >= 0");
  }
  std::vector<Vec3> vs = s.v_star, us = s.u_star;
  if (vs.empty()) vs.assign(nn, Vec3(0, 0, 1));
  if (us.empty()) us.assign(nn, Vec3::Zero());
  require(vs.size() == nn, "v_star must have N+1 rows");
  require(us.size() == nn, "u_star must have N+1 rows");
  for (size_t j = 0; j < nn; ++j) {
    require(finite3(vs[j]) && finite3(us[j]), "v_star/u_star must be finite");
    require(vs[j].z() > 0, "v_star z-component must be positive (no inverted reference)");
  }
  require(s.p0.allFinite() && s.R0.allFinite(), "base pose must be finite");
  require((s.R0.transpose() * s.R0 - Mat3::Identity()).norm() < 1e-9 && s.R0.determinant() > 0,
          "R0 must be a rotation matrix");

  a_pts_ = to_points(s.dim_a);
  b_pts_ = s.shape == SectionShape::Rectangular ? to_points(s.dim_b) : a_pts_;
  if (!s.b_se.empty()) {
    bse_pts_ = to_points(s.b_se);
    bbt_pts_ = to_points(s.b_bt);
  }
  v_star_pts_ = to_points(vs);
  u_star_pts_ = to_points(us);
}

SectionProps RodModel::section(int k, double scale) const {
  SectionProps p;
  const double a = a_pts_[k] * scale, b = b_pts_[k] * scale;
  double torsion;  // torsional stiffness constant [m^4]
  if (spec_.shape == SectionShape::Circular) {
    p.area = M_PI * a * a;
    const double I = M_PI * a * a * a * a / 4.0;
    p.inertia = Vec3(I, I, 2.0 * I);
    torsion = 2.0 * I;
  } else {
    p.area = a * b;
    p.inertia = Vec3(a * b * b * b / 12.0, b * a * a * a / 12.0, 0.0);
    p.inertia.z() = p.inertia.x() + p.inertia.y();
    // Saint-Venant torsion constant of a rectangle (long side c, short side d).
    const double c = std::max(a, b), d = std::min(a, b);
    torsion = c * d * d * d * (1.0 / 3.0 - 0.21 * (d / c) * (1.0 - std::pow(d / c, 4) / 12.0));
  }
  const double G = spec_.G, E = spec_.E;
  // (3.9): K_se = diag(kappa G, kappa G, E) A (kappa: alpha_c of (3.9), see rod_model.hpp), K_bt = diag(E Ix, E Iy, G J).
  p.k_se = Vec3(alpha_c() * G * p.area, alpha_c() * G * p.area, E * p.area);
  p.k_bt = Vec3(E * p.inertia.x(), E * p.inertia.y(), G * torsion);
  if (bse_pts_.empty()) {
    p.b_se = spec_.tau * p.k_se;  // B = tau K (3.9)
    p.b_bt = spec_.tau * p.k_bt;
  } else {
    // Explicit damping scales with the section like the stiffness it belongs to.
    const double s2 = scale * scale;
    p.b_se = bse_pts_[k] * s2;
    p.b_bt = bbt_pts_[k] * s2 * s2;
  }
  return p;
}

}  // namespace softarm
