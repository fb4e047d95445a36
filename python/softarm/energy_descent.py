"""Static equilibrium by descent on the discrete energy: an independent check of the shooting
statics (a different discretization and a different solver, same physics).

The discrete energy of softarm/stability.py (interval strains from the end nodes) plus the
potential of dead loads (gravity and buoyancy, distributed and tip forces, the tip mass's
weight) is minimized over the node positions and rotations from the straight rod by damped
Newton steps: (H + mu M) d = -g with mu raised until the energy falls, as in
Levenberg-Marquardt. A descent method cannot climb to another equilibrium: from the straight rod
it finds the minimum that the arm falls into, not a loop that a Newton solve of the equilibrium
equations may find from the same start. Banded linear algebra; the Hessian is formed densely (validation sizes, N <= 200).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solveh_banded

from softarm.stability import _exp, elastic_energy, elastic_energy_and_gradient, second_variation

__all__ = ["minimize_energy"]


def _dead_loads(sim) -> np.ndarray:
    """Dead force per node [N] (N+1, 3): weight minus buoyancy, distributed and tip forces."""
    rod = sim.rod
    N, ds = rod.N, rod.length / rod.N
    w = np.full(N + 1, ds)
    w[[0, -1]] *= 0.5
    f_dist, _ = sim._distributed_loads()
    F = ((rod.density - sim.fluid_density) * rod.area())[:, None] * sim.gravity[None] * w[:, None]
    F += f_dist * w[:, None]
    F[-1] += sim.tip_force + sim.tip_mass * sim.gravity
    return F


def minimize_energy(sim, tol: float = 1e-10, max_iterations: int = 500):
    """Positions (N+1, 3) [m] and rotations (N+1, 3, 3) of the energy minimum reached from the
    straight rod, and the number of iterations. ``sim``'s loads are used; its state is not.

    Raises RuntimeError if the gradient (scaled by the loads) does not fall below ``tol``.
    """
    from softarm.statics import _sections

    rod = sim.rod
    N, ds = rod.N, rod.length / rod.N
    sec, _, _ = _sections(sim)
    R0 = np.asarray(rod.base_rotation, float)
    p = np.asarray(rod.base_position, float) + rod.s[:, None] * R0[:, 2][None]
    R = np.repeat(R0[None], N + 1, 0)
    F = _dead_loads(sim)
    scale = max(np.abs(F).sum(), 1e-300)

    def energy(p, R):
        return elastic_energy(p, R, ds, sec) - float(np.sum(F * p))

    rot = np.maximum(sec.rot_inertia, (sec.mass * ds * ds / 12.0)[:, None])
    M = np.concatenate([np.repeat(sec.mass[1:, None], 3, 1), rot[1:]], 1).ravel()
    mu = 1e-3 * np.max(np.abs(second_variation(p, R, ds, sec).diagonal()) / M)
    E = energy(p, R)
    for it in range(1, max_iterations + 1):
        _, g = elastic_energy_and_gradient(p, R, ds, sec)
        g = g - np.concatenate([F[1:], np.zeros((N, 3))], 1).ravel()
        if np.max(np.abs(g)) < tol * scale:
            return p, R, it
        H = second_variation(p, R, ds, sec)
        H = 0.5 * (H + H.T)
        while True:
            A = H + mu * np.diag(M)
            band = np.zeros((12, A.shape[0]))  # interval couplings reach 11 unknowns
            for k in range(12):
                band[k, : A.shape[0] - k] = np.diagonal(A, -k)
            try:
                d = -solveh_banded(band, g, lower=True).reshape(N, 6)
            except np.linalg.LinAlgError:
                mu *= 10
                continue
            p2 = p.copy()
            p2[1:] += d[:, :3]
            R2 = R.copy()
            R2[1:] = R[1:] @ _exp(d[:, 3:])
            E2 = energy(p2, R2)
            if E2 <= E:
                p, R, E = p2, R2, E2
                mu = max(mu / 10, 1e-12)
                break
            mu *= 10
            if mu > 1e30:
                raise RuntimeError("energy descent stalled: no step lowers the energy")
    raise RuntimeError(f"energy descent did not converge in {max_iterations} iterations")
