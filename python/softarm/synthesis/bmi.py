"""Structured H-inf state feedback by alternating LMIs: Section 2.1.4 and Algorithms 1-3.

All algorithms minimize gamma in the BMI (2.10) over ``K`` with a sparsity mask (for the beam
the tridiagonal set S of (2.9)) and ``P > 0``, alternating the convex half-steps of
``softarm.synthesis.lmi``. Every iterate's gamma is the certified closed-loop norm of its K
(Hamiltonian bisection), and the returned controller is re-certified at the end.

Optional constraints, for any algorithm:

* ``decay_rate`` alpha (1/s): the synthesis runs on ``A + alpha I`` so that the certificate
  (2.10) also proves every closed-loop pole lies left of ``-alpha``.
* ``gain_bound``: ``|K_ij| <= gain_bound`` in every K-step (Algorithm 3's purpose).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from softarm.synthesis.hinf_norm import NormResult, hinf_norm
from softarm.synthesis.lmi import (
    KStep,
    PStep,
    k_step,
    k_step_unstructured,
    lmi_gamma,
    p_step,
    stabilizability_P0,
)
from softarm.synthesis.plant import RegulatorPlant, check_mask


@dataclass
class SynthesisResult:
    """Outcome of a structured synthesis.

    ``K`` (nu, n) has exactly the mask's sparsity; ``gamma_certified`` is the certified
    closed-loop H-inf norm of the *unshifted* plant; ``gamma_lmi`` the level at which the
    returned ``P`` (n, n) satisfies (2.10) (for the shifted plant when ``decay_rate > 0``);
    ``history`` a list of dicts (``iteration``, ``step`` 'K' or 'P', ``gamma``); ``wall_time_s``.
    """

    algorithm: str
    K: np.ndarray
    P: np.ndarray
    gamma_certified: float
    gamma_lmi: float
    norm: NormResult
    iterations: int
    wall_time_s: float
    decay_rate_constraint: float = 0.0
    history: list = field(default_factory=list)
    converged: bool = True


def _log(verbose: bool, msg: str) -> None:
    if verbose:
        print(msg, file=sys.stderr, flush=True)


def _prepare(plant: RegulatorPlant, mask, decay_rate: float) -> tuple[RegulatorPlant, np.ndarray]:
    work = plant.reduced()
    work.check_stabilizable(alpha=decay_rate)
    mask = check_mask(work, mask, alpha=decay_rate)
    if decay_rate:
        work = work.shifted(decay_rate)
    return work, mask


@dataclass
class InitState:
    """Output of the Section 2.1.4 initialization: ``K`` (structured), ``P``, ``gamma``,
    ``history``, ``wall_time_s``; ``plant``/``mask`` are the working (reduced, shifted) ones."""

    K: np.ndarray
    P: np.ndarray
    gamma: float
    history: list
    wall_time_s: float
    plant: RegulatorPlant
    mask: np.ndarray
    decay_rate: float


def initialize(plant: RegulatorPlant, mask: np.ndarray, decay_rate: float = 0.0,
               rows_per_round: int = 1, gain_bound: float | None = None,
               p0_method: str = "riccati", verbose: bool = False) -> InitState:
    """Initialization of Section 2.1.4.

    1. P_0 from the controllability LMI (2.11).
    2. K-step with K unconstrained, then a P-step.
    3. Rounds: constrain ``rows_per_round`` more rows of K to the mask (last row first, as in
       the dissertation), K-step, P-step; until all rows follow the mask.

    Raises ValueError for a non-stabilizable plant or a mask that cannot stabilize it.
    """
    t0 = time.perf_counter()
    work, mask = _prepare(plant, mask, decay_rate)
    if rows_per_round < 1:
        raise ValueError(f"rows_per_round must be >= 1, got {rows_per_round}")
    P = stabilizability_P0(work, method=p0_method)  # (2.11)
    K = -work.B2.T @ P
    history = []
    nu = work.nu
    n_fixed = 0
    rnd = 0
    while True:
        cur = np.ones_like(mask)
        if n_fixed:
            cur[nu - n_fixed:] = mask[nu - n_fixed:]
        try:
            if np.all(cur) and gain_bound is None:
                ks = k_step_unstructured(work, P)  # exact, closed form
            else:
                ks = k_step(work, P, cur, K, gain_bound=gain_bound)
        except ValueError as exc:
            raise ValueError(f"Section 2.1.4 initialization of {plant.name!r} failed at round "
                             f"{rnd} ({n_fixed} structured rows): no admissible K satisfies "
                             f"(2.10) with the P of the previous round ({exc}); try another "
                             f"rows_per_round") from exc
        K = ks.K
        history.append({"iteration": rnd, "step": "K", "gamma": ks.gamma_lmi})
        ps = _p_step_or_fail(work, K, plant.name)
        P = ps.P
        history.append({"iteration": rnd, "step": "P", "gamma": ps.norm.gamma})
        _log(verbose, f"[init] round {rnd}: {n_fixed}/{nu} rows structured, "
                      f"gamma = {ps.norm.gamma:.5f}")
        if n_fixed == nu:
            break
        n_fixed = min(nu, n_fixed + rows_per_round)
        rnd += 1
    return InitState(K, P, ps.norm.gamma, history, time.perf_counter() - t0, work, mask,
                     decay_rate)


def initialize_from_gain(plant: RegulatorPlant, mask: np.ndarray, K0: np.ndarray,
                         decay_rate: float = 0.0, p_margin: float = 1e-2) -> InitState:
    """Start Algorithms 1-3 from a given structured gain instead of Section 2.1.4.

    ``K0`` (nu, n) must follow ``mask`` and keep every closed-loop pole left of
    ``-decay_rate``; the start is the P-step at K0 (gamma = its certified norm). For the beam a
    per-segment PD gain from the modal analysis (docs/beam_hinf.md) is such a start; the
    2.1.4 route structures K in one jump from the unstructured optimum and lands near 2.
    Raises ValueError for a gain outside the mask or one that violates the decay constraint.
    """
    t0 = time.perf_counter()
    work, mask = _prepare(plant, mask, decay_rate)
    K0 = np.asarray(K0, dtype=float)
    if K0.shape != mask.shape:
        raise ValueError(f"K0 must have shape {mask.shape}, got {K0.shape}")
    if np.any(K0[~mask] != 0):
        raise ValueError("K0 has non-zero entries outside the mask")
    ps = _p_step_or_fail(work, K0, plant.name, p_margin)
    history = [{"iteration": 0, "step": "P", "gamma": ps.norm.gamma}]
    return InitState(K0.copy(), ps.P, ps.norm.gamma, history, time.perf_counter() - t0, work,
                     mask, decay_rate)


def _p_step_or_fail(work: RegulatorPlant, K: np.ndarray, name: str,
                    margin: float = 1e-2) -> PStep:
    Acl = work.A + work.B2 @ K
    ab = float(np.max(np.linalg.eigvals(Acl).real))
    if ab >= 0:
        raise ValueError(f"K-step returned a gain that does not stabilize {name!r} "
                         f"(spectral abscissa {ab:.3e})")
    return p_step(work, K, margin=margin)


def _finish(name, init: InitState, plant: RegulatorPlant, K, P, gamma_lmi, it, t0, history,
            converged) -> SynthesisResult:
    norm = hinf_norm(*plant.reduced().closed_loop(K))
    if init.decay_rate:
        shifted_norm = hinf_norm(*init.plant.closed_loop(K))
        if shifted_norm.gamma > gamma_lmi * (1 + 1e-6):
            raise ValueError(f"{name}: certificate check failed (shifted norm "
                             f"{shifted_norm.gamma} > LMI gamma {gamma_lmi})")
    elif norm.gamma > gamma_lmi * (1 + 1e-6):
        raise ValueError(f"{name}: certificate check failed (norm {norm.gamma} > LMI gamma "
                         f"{gamma_lmi})")
    if not np.all(K[~init.mask] == 0):
        raise ValueError(f"{name}: K left the mask")
    return SynthesisResult(name, K, P, norm.gamma, gamma_lmi, norm, it,
                           time.perf_counter() - t0 + init.wall_time_s, init.decay_rate,
                           init.history + history, converged)


def algorithm1(plant: RegulatorPlant, mask, init: InitState | None = None, tol: float = 1e-4,
               max_iter: int = 30, decay_rate: float = 0.0, gain_bound: float | None = None,
               verbose: bool = False, p_margin: float = 1e-2, **init_kw) -> SynthesisResult:
    """Algorithm 1 (standard iteration): K-step with P fixed, then P-step, until
    ``|gamma_k - gamma_k-1| <= tol``. Returns a SynthesisResult."""
    return algorithm2(plant, mask, init=init, tol=tol, max_iter=max_iter, alpha=1.0,
                      decay_rate=decay_rate, gain_bound=gain_bound, verbose=verbose,
                      p_margin=p_margin, _name="algorithm_1", **init_kw)


def algorithm2(plant: RegulatorPlant, mask, init: InitState | None = None, alpha: float = 0.5,
               tol: float = 1e-4, max_iter: int = 40, decay_rate: float = 0.0,
               gain_bound: float | None = None, verbose: bool = False, p_margin: float = 1e-2,
               _name: str = "algorithm_2", **init_kw) -> SynthesisResult:
    """Algorithm 2 (modified iteration): damped updates ``K_k+1 = K_k + alpha (K - K_k)`` and
    ``P_k+1 = P_k + alpha (P - P_k)`` with ``alpha`` in (0, 1]; alpha = 1 is Algorithm 1.

    gamma_k (line 9) is the P-step optimum, i.e. the certified norm of K_k+1.
    """
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    if init is None:
        init = initialize(plant, mask, decay_rate=decay_rate, gain_bound=gain_bound,
                          verbose=verbose, **init_kw)
    work, mask = init.plant, init.mask
    t0 = time.perf_counter()
    K, P, gamma_prev = init.K.copy(), init.P.copy(), init.gamma
    history = []
    best = (gamma_prev, K.copy(), P.copy())
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        ks: KStep = k_step(work, P, mask, K, gain_bound=gain_bound)  # line 4
        history.append({"iteration": it, "step": "K", "gamma": ks.gamma_lmi})
        K = K + alpha * (ks.K - K)  # line 5
        ps = _p_step_or_fail(work, K, plant.name, p_margin)  # line 7
        P = ps.P if alpha == 1.0 else P + alpha * (ps.P - P)  # line 8
        gamma = ps.norm.gamma  # line 9
        history.append({"iteration": it, "step": "P", "gamma": gamma})
        _log(verbose, f"[{_name}] iteration {it}: gamma = {gamma:.6f}")
        if gamma < best[0]:
            best = (gamma, K.copy(), ps.P.copy())
        if abs(gamma - gamma_prev) <= tol:  # line 2
            converged = True
            break
        gamma_prev = gamma
    gamma, K, P = best
    g_lmi = lmi_gamma(work, P, K)
    return _finish(_name, init, plant, K, P, g_lmi, it, t0, history, converged)


def algorithm3(plant: RegulatorPlant, mask, init: InitState | None = None,
               eps1: float = 0.5, eps2: float | None = None, tol: float = 1e-4,
               max_iter: int = 40, decay_rate: float = 0.0, gain_bound: float | None = None,
               verbose: bool = False, p_margin: float = 1e-2, **init_kw) -> SynthesisResult:
    """Algorithm 3 (bounded steps): (2.12) K-step with ``|Delta K_ij| <= eps1``, then (2.13)
    P-step with ``|Delta P_ij| <= eps2``.

    (2.13) is solved on the segment from P toward the unconstrained (Riccati) optimum P*:
    ``P_a = P + t (P* - P)`` with the largest ``t <= 1`` meeting the bound; gamma_b is the
    smallest gamma with (2.10) at (P_a, K) (bisection). This keeps the bound exactly and needs
    no n x n SDP. ``eps2=None`` uses ``0.5 * max|P|`` of the initial P. Gains in units of K.
    """
    if eps1 <= 0:
        raise ValueError(f"eps1 must be > 0, got {eps1}")
    if init is None:
        init = initialize(plant, mask, decay_rate=decay_rate, gain_bound=gain_bound,
                          verbose=verbose, **init_kw)
    work, mask = init.plant, init.mask
    t0 = time.perf_counter()
    K, P = init.K.copy(), init.P.copy()
    if eps2 is None:
        eps2 = 0.5 * float(np.max(np.abs(P)))
    if eps2 <= 0:
        raise ValueError(f"eps2 must be > 0, got {eps2}")
    gamma_prev = init.gamma
    history = []
    converged = False
    it = 0
    gamma_b = lmi_gamma(work, P, K)
    for it in range(1, max_iter + 1):
        ks = k_step(work, P, mask, K, gain_bound=gain_bound, center=K, radius=eps1)  # (2.12)
        K = ks.K  # line 4: K = K + Delta K
        history.append({"iteration": it, "step": "K", "gamma": ks.gamma_lmi})
        ps = _p_step_or_fail(work, K, plant.name, p_margin)
        dP = ps.P - P
        t = min(1.0, eps2 / max(float(np.max(np.abs(dP))), 1e-300))  # (2.13) bound
        P_try = P + t * dP
        gamma_b = lmi_gamma(work, P_try, K)
        if not np.isfinite(gamma_b):
            P_try, gamma_b = P, lmi_gamma(work, P, K)
        P = P_try  # line 6
        history.append({"iteration": it, "step": "P", "gamma": gamma_b})
        _log(verbose, f"[algorithm_3] iteration {it}: gamma_b = {gamma_b:.6f} "
                      f"(norm {ps.norm.gamma:.6f})")
        if abs(gamma_b - gamma_prev) <= tol:
            converged = True
            break
        gamma_prev = gamma_b
    return _finish("algorithm_3", init, plant, K, P, gamma_b, it, t0, history, converged)
