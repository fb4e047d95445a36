// Per-node loads evaluated inside the arc-length integration (shared/DESIGN.md section 2).
// Environment terms (gravity, buoyancy, square-law drag (3.22)) and caller arrays are built in;
// actuator and controller terms plug in through NodeTerm, evaluated at every RK4 stage.
#pragma once
#include "softarm/types.hpp"

namespace softarm {

struct Environment {
  Vec3 gravity = Vec3::Zero();   // g [m/s^2], global frame
  double fluid_density = 0.0;    // rho_w [kg/m^3]; buoyancy (rho - rho_w) A g in (3.22)
  Mat3 drag = Mat3::Zero();      // C [N s^2/m^3]: f_drag = -R C (q (.) |q|) per unit length (3.22)
};

// Load at the free end (3.7 with a load): n(L) = F + m_tip (g - a_tip), m(L) = M.
struct TipLoad {
  Vec3 force = Vec3::Zero();    // [N], global frame
  Vec3 moment = Vec3::Zero();   // [N m], global frame
  double mass = 0.0;            // point mass at the tip [kg]
  // Follower wrench in the tip's local frame (e.g. a distal actuator): adds R(L) F, R(L) M.
  Vec3 follower_force = Vec3::Zero();   // [N], local frame at s = L
  Vec3 follower_moment = Vec3::Zero();  // [N m], local frame at s = L
};

// Local kinematics at one evaluation point, handed to NodeTerm::add.
struct PointKinematics {
  int point;      // 0 .. 2N (2j = node j, 2j+1 = midpoint of interval j)
  double s;       // arc length [m]
  double t;       // time of the step being solved [s]
  const Mat3* R;  // orientation
  const Vec3* p;  // position [m]
  // References to the integrator's values at this stage (valid during the call only).
  const Vec3 &v, &u, &q, &w;       // strains, velocities (local frame)
  const Vec3 &vt, &ut, &qt, &wt;   // time derivatives by the BDF formula (3.3)
  // The interval whose arc-length step this evaluation belongs to, where the caller says so:
  // the trapezoidal rule in arc length evaluates a node once for each interval beside it.
  // -1: an RK4 stage (the first stage of interval j is node j's evaluation with record_node
  // = j, the last one node j + 1's with record_node = -1).
  int interval = -1;
};

// A per-node term of (3.4), e.g. an actuator or the inverse-dynamics controller (3.10).
// `f_known`, `l_known` are the loads already summed at this point (environment + external);
// the term adds its own force and moment (global frame, per unit length) to `f`, `l`.
class NodeTerm {
 public:
  virtual ~NodeTerm() = default;
  // Called once before the boundary-value solve of a step (t: new time, c0: BDF coefficient).
  virtual void begin_step(double /*t*/, double /*c0*/) {}
  // Called at every stage; `record_node` is the node index when this is a node evaluation
  // (so the term may store its output there), else -1. Must not allocate.
  virtual void add(const PointKinematics& k, const Vec3& f_known, const Vec3& l_known,
                   int record_node, Vec3& f, Vec3& l) = 0;
  // Optional fast path for a term that prescribes the internal wrench itself (an
  // inverse-dynamics law whose loads make n, m follow a commanded profile): return true and
  // write n_s, m_s (global frame); (3.1) is then not evaluated at this point, and add() is
  // called only at node evaluations, to record the loads. Used when the term is the only one.
  virtual bool wrench_derivative(const PointKinematics& /*k*/, int /*record_node*/, Vec3& /*n_s*/,
                                 Vec3& /*m_s*/) {
    return false;
  }
  // True when wrench_derivative prescribes n_s, m_s at every point in this step: the
  // arc-length ODE's n, m then no longer pass through the rod's inertia and stiffness, so
  // single shooting is not stiff (no exp(lambda L) growth), and AutoSolver takes it.
  virtual bool prescribes_wrench() const { return false; }
};

}  // namespace softarm
