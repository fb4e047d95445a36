// Shooting segments down to collocation over all nodes (shared/DESIGN.md 3.2): the rod is cut
// into M segments (2 <= M <= N) whose start states are unknowns; M = N is one RK4 interval per
// segment, a collocation Newton over all nodes. Each segment is integrated by the same RK4
// stage-slot scheme as single shooting (arclength.cpp), so every M gives the same discrete
// solution as single shooting, with its amplification exp(lambda L) cut to exp(lambda L / M).
// AutoSolver chooses M from the sensitivity estimate (solver_choice.hpp).
//
// Unknowns: n(0), m(0) (6, scaled as single shooting's) and 18 per interior segment start
// (p, a rotation increment, n, m, q, w). Newton's method on the almost-block-diagonal system
// (abd_lu.hpp: O(M) work and stable row pivoting; without node terms the positions are solved
// by a recurrence after the other 15 unknowns per node), with a difference Jacobian (the
// columns of a segment start integrated kMaxLanes at a time in SIMD lanes, optionally with RK4
// steps of two or three intervals: CollocationOptions::jacobian_stride) whose factorization is
// kept across steps while it contracts well and a refresh is not expected to save work (a cost
// model in iterations, collocation.cpp). The residual sweeps integrate the segments side by
// side, one per lane (ArcLength::integrate_segment_group). The segment starts are predicted
// from the last steps (the last solution or the linear prediction, whichever predicted the last
// step best); a trust region on the geometry keeps Newton from jumping to another root.
#pragma once
#include <memory>

#include "softarm/shooting.hpp"

namespace softarm {

// How an interval is discretized in arc length. RK4: classic RK4 with its stage slots, as single
// shooting (fourth order). Trapezoidal: y_j+1 - y_j = ds/2 (f(y_j) + f(y_j+1)) with
// R_j+1 = R_j cay(ds/2 (u_j + u_j+1)) and f at the nodes only (their own slots): second order,
// but A-stable and symmetric in arc length, so it stays sound where lambda ds is beyond RK4's
// stability interval (about 2.8), where RK4 collocation diverges; with the trapezoidal rule in
// time it is the box scheme, whose linearized energy is conserved (docs/cosserat.md).
// Staggered: the strains and internal wrench at the interval midpoints, the kinematics and the
// momentum balance of a cell of length ds at each node (lumped mass, as discrete elastic rods):
// y_j+1 - y_j = ds f(midpoint) for p, R, q, w and n_j+3/2 - n_j+1/2 = ds (node j + 1's
// inertia and loads) for n, m, with the moment of the forces about the node. Second order and
// symmetric; a grid-scale wave has the finite frequency 2 c / ds, where the trapezoidal
// rule's is infinite, so that, unresolved, it becomes the period-2 mode of the trapezoidal rule
// in time (undamped, and grown by the nonlinearity on soft arms at small dt: docs/cosserat.md).
// No node terms.
enum class ArcLengthScheme { RK4, Trapezoidal, Staggered };

struct CollocationOptions {
  ArcLengthScheme scheme = ArcLengthScheme::RK4;
  int segments = 0;         // M; 0: N (one interval per segment) unless set_segments is called
  double tol = 1e-7;        // max-norm of the scaled residual
  int max_iterations = 60;
  // A kept factorization is refreshed when one Newton step reduces |F|_2 by less than this.
  double refresh_ratio = 0.25;
  // RK4 difference columns: 1 as the residual's RK4 steps, 2 or 3 with steps of that many
  // intervals (1/2 or 1/3 of the work; the Jacobian is accurate to about
  // (lambda stride ds)^5 / 120 relative, see choose_jacobian_stride in solver_choice.hpp).
  int jacobian_stride = 1;
};

// SolveReport::flag of CollocationSolver: 0 converged, -1 no decrease along the Newton
// direction, -2 singular Jacobian, -3 iteration limit, -4 non-finite right-hand side.
class CollocationSolver : public BoundarySolver {
 public:
  explicit CollocationSolver(const CollocationOptions& opt = {});
  ~CollocationSolver() override;
  CollocationSolver(const CollocationSolver&) = delete;
  CollocationSolver& operator=(const CollocationSolver&) = delete;

  SolveReport solve(ArcLength& ode, Eigen::Matrix<double, 6, 1>& x, bool fresh_jacobian) override;
  // Record the last committed solution (ws.cur) for the prediction when this solver is not
  // called at every step. Idempotent within a step.
  void observe(ArcLength& ode);
  // Jacobian refreshes (difference Jacobian + factorization) since construction.
  long factorizations() const;
  // Use M segments from the next solve on (0: CollocationOptions::segments); a change of M
  // reallocates the solver's buffers once. segments(): the M of the last solve.
  void set_segments(int M);
  int segments() const;
  // The RK4 difference columns' stride (1, 2 or 3) from the next refresh on.
  void set_jacobian_stride(int stride);
  int jacobian_stride() const;
  // The arc-length scheme from the next solve on; Trapezoidal and Staggered imply one interval
  // per segment.
  void set_scheme(ArcLengthScheme scheme);
  ArcLengthScheme scheme() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace softarm
