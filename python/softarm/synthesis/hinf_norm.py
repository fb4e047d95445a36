"""Independent H-infinity norm of a stable LTI system by Hamiltonian bisection.

For ``G(s) = C (sI - A)^-1 B + D`` with A Hurwitz and ``gamma > sigma_max(D)``, ``gamma`` is
a singular value of ``G(j omega)`` exactly when ``j omega`` is an eigenvalue of the Hamiltonian

    H(gamma) = [[A_r, B R^-1 B^T], [-C^T (I + D R^-1 D^T) C, -A_r^T]],
    R = gamma^2 I - D^T D,  A_r = A + B R^-1 D^T C.

So ``||G||_inf < gamma`` iff H(gamma) has no eigenvalue on the imaginary axis. The bracket
``[lower, upper]`` is shrunk by bisection; every imaginary-axis crossing found on the way is
also used to raise ``lower`` to the largest singular value attained at the midpoints of the
crossing intervals (Boyd-Balakrishnan / Bruinsma-Steinbuch), which makes it converge in a few
steps. ``lower`` is always a value attained at a frequency and ``upper`` always passed the
Hamiltonian test, so the certified value ``upper`` is a true upper bound up to the
eigenvalue-on-axis tolerance (see ``imag_tol``).

This module uses only numpy/scipy; tests cross-check it against python-control/slycot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NormResult:
    """Certified H-infinity norm.

    ``gamma`` (= ``upper``) is certified: H(upper) has no imaginary-axis eigenvalue. ``lower``
    is ``sigma_max(G(j omega_peak))``, attained. ``omega_peak`` in rad/s (``inf`` when the peak
    is the feedthrough). ``iterations`` counts Hamiltonian eigen-solves.
    """

    gamma: float
    lower: float
    upper: float
    omega_peak: float
    iterations: int
    spectral_abscissa: float


def sigma_max(A, B, C, D, omega: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Largest singular value of ``G(j omega)`` and its left/right singular vectors.

    Returns ``(sigma, u, v)`` with ``u`` shape (p,), ``v`` shape (m,) complex;
    ``omega = inf`` gives the feedthrough D.
    """
    if not np.isfinite(omega):
        G = np.asarray(D, dtype=complex)
    else:
        n = A.shape[0]
        X = np.linalg.solve(1j * omega * np.eye(n) - A, B)
        G = C @ X + D
    U, s, Vh = np.linalg.svd(G)
    return float(s[0]), U[:, 0], Vh[0].conj()


def _hamiltonian(A, B, C, D, gamma: float) -> np.ndarray:
    m = B.shape[1]
    R = gamma**2 * np.eye(m) - D.T @ D
    Rinv = np.linalg.inv(R)
    Ar = A + B @ Rinv @ D.T @ C
    Q = C.T @ (np.eye(C.shape[0]) + D @ Rinv @ D.T) @ C
    return np.block([[Ar, B @ Rinv @ B.T], [-Q, -Ar.T]])


def _axis_frequencies(H: np.ndarray, imag_tol: float) -> np.ndarray:
    """Nonnegative frequencies of eigenvalues of H lying on the imaginary axis (within tol)."""
    ev = np.linalg.eigvals(H)
    scale = max(1.0, np.max(np.abs(ev)))
    on_axis = np.abs(ev.real) <= imag_tol * scale
    w = np.abs(ev[on_axis].imag)
    return np.unique(np.round(w, 12))


def hinf_norm(A, B, C, D, rtol: float = 1e-6, imag_tol: float = 1e-8, max_iter: int = 200,
              accelerate: bool = True) -> NormResult:
    """H-infinity norm of a continuous-time system, certified by Hamiltonian bisection.

    Parameters: ``A`` (n, n), ``B`` (n, m), ``C`` (p, n), ``D`` (p, m) (any consistent units; the
    norm is in output units per input unit). ``rtol`` relative width of the final bracket.
    ``imag_tol``: an eigenvalue ``lambda`` counts as imaginary when
    ``|Re lambda| <= imag_tol * max(1, max |eig|)`` (a larger value is more conservative).
    ``accelerate=False`` gives plain bisection.

    Raises ValueError when A is not Hurwitz (the norm is infinite) or shapes disagree.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    C = np.atleast_2d(np.asarray(C, dtype=float))
    D = np.atleast_2d(np.asarray(D, dtype=float))
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0],
                                                                               B.shape[1]):
        raise ValueError(f"inconsistent shapes A{A.shape} B{B.shape} C{C.shape} D{D.shape}")
    eig = np.linalg.eigvals(A)
    abscissa = float(np.max(eig.real))
    if abscissa >= 0:
        raise ValueError(f"A is not Hurwitz (spectral abscissa {abscissa:.3e} >= 0): the "
                         "H-infinity norm is infinite")
    # Lower bound: feedthrough, DC, and the frequencies of the lightly damped poles.
    cand = [0.0] + list(np.abs(eig.imag))
    best_w, lower = np.inf, float(np.linalg.norm(D, 2))
    for w in cand:
        s, _, _ = sigma_max(A, B, C, D, w)
        if s > lower:
            lower, best_w = s, w
    if lower == 0.0:
        return NormResult(0.0, 0.0, 0.0, 0.0, 0, abscissa)
    d_norm = float(np.linalg.norm(D, 2))
    upper = np.inf
    it = 0
    while not (np.isfinite(upper) and upper - lower <= rtol * lower):
        if it >= max_iter:
            raise ValueError(f"H-infinity norm did not converge in {max_iter} Hamiltonian "
                             f"solves (bracket [{lower}, {upper}])")
        if accelerate:
            gamma = lower * (1.0 + 0.5 * rtol)
        elif np.isfinite(upper):
            gamma = 0.5 * (lower + upper)
        else:
            gamma = 2.0 * lower
        gamma = max(gamma, d_norm * (1.0 + 1e-12))
        it += 1
        freqs = _axis_frequencies(_hamiltonian(A, B, C, D, gamma), imag_tol)
        crossed = False
        if freqs.size:
            # A genuine crossing has sigma_max(G(j w)) >= gamma (up to rounding); raise lower to
            # the best value at the crossings and at midpoints of consecutive crossings.
            pts = list(freqs)
            if freqs.size > 1:
                pts += list(0.5 * (freqs[1:] + freqs[:-1]))
            for w in pts:
                s, _, _ = sigma_max(A, B, C, D, w)
                if s >= gamma * (1.0 - 1e-9):
                    crossed = True
                if s > lower:
                    lower, best_w = s, w
        if crossed:
            lower = max(lower, gamma * (1.0 - 1e-9)) if not accelerate else lower
            if accelerate and lower < gamma:
                # rounding put the attained value just below gamma: accept it as converged
                # only if a later test at a larger gamma passes; nudge lower up to gamma.
                lower = gamma
        else:
            upper = gamma
    return NormResult(gamma=float(upper), lower=float(min(lower, upper)), upper=float(upper),
                      omega_peak=float(best_w), iterations=it, spectral_abscissa=abscissa)
