// Immutable description of a Cosserat rod (geometry, material, discretization), Section 3.1.1.
// Pinocchio-style: this is the "Model"; everything that changes in time lives in Workspace.
#pragma once
#include <vector>

#include "softarm/types.hpp"

namespace softarm {

enum class SectionShape { Circular, Rectangular };

// What the caller specifies. Arrays are per node (N+1 entries, node j at s = j L / N).
struct RodSpec {
  double length = 0.0;   // L [m]
  int n_intervals = 0;   // N (ds = L / N); the rod has N + 1 nodes
  SectionShape shape = SectionShape::Circular;
  std::vector<double> dim_a;  // radius [m] (circular) or width along local x [m] (rectangular)
  std::vector<double> dim_b;  // unused (circular) or height along local y [m] (rectangular)
  double E = 0.0;             // Young's modulus [Pa]
  double G = 0.0;             // shear modulus [Pa]
  double rho = 0.0;           // density [kg/m^3]
  double tau = 0.0;           // damping time constant [s]: B = tau K (3.9)
  // Timoshenko shear coefficient kappa in K_se = diag(kappa G A, kappa G A, E A); 0 chooses
  // default_shear_coefficient(shape, E / (2 G) - 1).
  double shear_coefficient = 0.0;
  // Optional explicit damping diagonals per node (N+1 x 3 each); when non-empty they replace tau K.
  std::vector<Vec3> b_se, b_bt;
  std::vector<Vec3> v_star, u_star;  // undeformed strains per node (default (0,0,1), 0)
  Vec3 p0 = Vec3::Zero();            // base position [m] (3.5)
  Mat3 R0 = Mat3::Identity();        // base orientation (3.5)
};

// Cross-section properties at one evaluation point (a node or an interval midpoint).
struct SectionProps {
  double area = 0.0;    // A [m^2]
  Vec3 inertia;         // diag(Ix, Iy, Iz) second moments of area [m^4] (J in (3.1))
  Vec3 k_se, k_bt;      // diagonals of K_se, K_bt (3.9)
  Vec3 b_se, b_bt;      // diagonals of B_se, B_bt
};

// Timoshenko shear coefficient of a solid section for Poisson ratio nu: circular
// 6 (1 + nu)^2 / (7 + 12 nu + 4 nu^2) (Timoshenko 1922; Kaneko 1975 found it the best fit for
// circles, 27/28 at nu = 0.5), rectangular 10 (1 + nu) / (12 + 11 nu) (Cowper 1966).
// nu is clamped to [-0.99, 0.5], the range of isotropic materials the formulas are meant for.
double default_shear_coefficient(SectionShape shape, double nu);

class RodModel {
 public:
  explicit RodModel(const RodSpec& spec);  // validates; throws InvalidArgument

  const RodSpec& spec() const { return spec_; }
  int N() const { return spec_.n_intervals; }
  int n_nodes() const { return spec_.n_intervals + 1; }
  int n_points() const { return 2 * spec_.n_intervals + 1; }  // nodes and midpoints
  double ds() const { return spec_.length / spec_.n_intervals; }
  // The shear coefficient of (3.9) (alpha_c there), as given or by default.
  double alpha_c() const { return kappa_; }
  double shear_coefficient() const { return kappa_; }

  // Section properties at point k (k = 2 j is node j, k = 2 j + 1 the midpoint of interval j),
  // for the reference (undeformed) section with its dimensions scaled by `dim_scale`.
  SectionProps section(int k, double dim_scale = 1.0) const;
  const Vec3& v_star(int k) const { return v_star_pts_[k]; }
  const Vec3& u_star(int k) const { return u_star_pts_[k]; }

 private:
  RodSpec spec_;
  double kappa_ = 0.0;  // shear coefficient
  std::vector<double> a_pts_, b_pts_;  // section dimensions at points
  std::vector<Vec3> bse_pts_, bbt_pts_;
  std::vector<Vec3> v_star_pts_, u_star_pts_;
};

}  // namespace softarm
