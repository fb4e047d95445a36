"""The regulator framework (2.8) for the beam, closed-loop simulation and damping metrics."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from softarm.beam.model import BeamParams, initial_condition_2_14, state_space
from softarm.synthesis.plant import RegulatorPlant


def beam_plant(params: BeamParams | None = None, N: int = 40, bc: str = "printed",
               reduced: bool = True) -> RegulatorPlant:
    """Generalized plant (2.8) of the N-segment beam.

    ``B1 = [B 0]`` (2N x 4N), ``B2 = B``, ``C1 = [C; 0]`` (3N x 2N), ``D11 = [[D, 0], [0, 0]]``
    (3N x 4N), ``D12 = [D; I]`` (3N x N). ``reduced=True`` drops the 3N identically zero
    disturbance columns (same closed-loop norm, smaller LMI). Defaults: Table 2.1, N = 40.
    """
    params = BeamParams.table_2_1() if params is None else params
    A, B, C, D = state_space(params, N, bc)
    n = 2 * N
    B1 = np.hstack([B, np.zeros((n, 3 * N))])  # (2.8)
    C1 = np.vstack([C, np.zeros((N, n))])
    D11 = np.block([[D, np.zeros((n, 3 * N))], [np.zeros((N, N)), np.zeros((N, 3 * N))]])
    D12 = np.vstack([D, np.eye(N)])
    plant = RegulatorPlant(A, B1, B, C1, D11, D12, name=f"beam N={N} bc={bc}")
    return plant.reduced() if reduced else plant


def simulate_closed_loop(A_cl: np.ndarray, x0: np.ndarray, T_s: float = 20.0,
                         dt_s: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Free response x(t) = expm(A_cl t) x0 on a uniform grid (exact, like lsim with u = 0).

    Returns ``(t, X)``: t shape (K,) in s, X shape (K, n) (m and m/s for the beam).
    """
    if dt_s <= 0 or T_s <= 0:
        raise ValueError(f"T_s and dt_s must be > 0, got {T_s}, {dt_s}")
    steps = round(T_s / dt_s)
    t = dt_s * np.arange(steps + 1)
    Phi = sla.expm(A_cl * dt_s)
    X = np.empty((steps + 1, x0.size))
    X[0] = x0
    for k in range(steps):
        X[k + 1] = Phi @ X[k]
    return t, X


def settling_time(t: np.ndarray, W: np.ndarray, band: float = 0.02) -> float:
    """Time (s) after which ``max_j |W(t, j)|`` stays within ``band`` of its initial maximum.

    ``W`` shape (K, N) (displacements). Returns ``inf`` if it has not settled by ``t[-1]``.
    """
    env = np.max(np.abs(W), axis=1)
    thr = band * env[0]
    above = np.nonzero(env > thr)[0]
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last == env.size - 1:
        return float("inf")
    return float(t[last + 1])


def response_metrics(plant: RegulatorPlant, K: np.ndarray, params: BeamParams | None = None,
                     T_s: float = 20.0, dt_s: float = 0.01, band: float = 0.02) -> dict:
    """Damping metrics of the closed loop ``A + B2 K`` for the (2.14) initial condition.

    Returns a dict: ``decay_rate_per_s`` (-max Re of the poles), ``settling_time_s`` (2% band,
    inf if not settled within T_s), ``max_gain`` (max |K_ij|), ``max_abs_w_at_5s_m``, and the
    arrays ``t`` (K,), ``w`` (K, N) for plotting.
    """
    params = BeamParams.table_2_1() if params is None else params
    N = plant.nu
    Acl = plant.A + plant.B2 @ K
    x0 = initial_condition_2_14(params, N)
    t, X = simulate_closed_loop(Acl, x0, T_s, dt_s)
    W = X[:, :N]
    i5 = int(np.searchsorted(t, 5.0))
    return {
        "decay_rate_per_s": float(-np.max(np.linalg.eigvals(Acl).real)),
        "settling_time_s": settling_time(t, W, band),
        "max_gain": float(np.max(np.abs(K))),
        "max_abs_w_after_5s_m": float(np.max(np.abs(W[i5:]))) if i5 < t.size else float("nan"),
        "t": t,
        "w": W,
    }
