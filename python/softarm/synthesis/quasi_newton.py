"""Our method beyond Algorithms 1-3: nonsmooth BFGS on the true structured H-inf norm.

Minimize ``f(K) = ||T_zw(K)||_inf`` (the closed loop of (2.10)) over the free entries of K in
a sparsity mask, directly, with no Lyapunov matrix P. f is nonsmooth but differentiable almost
everywhere; at a K where the peak is attained at one frequency omega_0 with a simple largest
singular value sigma (left/right singular vectors u, v),

    d sigma = Re(u^H dT(j omega_0) v),
    dT = D12 dK R B1 + Ccl R B2 dK R B1,   R = (j omega_0 I - Acl)^-1,

so ``grad_K f = Re(conj(l) (R B1 v)^T)`` with ``l^H = u^H (D12 + Ccl R B2)``, restricted to the
mask. BFGS with a weak-Wolfe line search is effective on such functions (Lewis and Overton,
the approach behind HIFOO and MATLAB's hinfstruct). Points whose closed-loop spectral abscissa
is above ``-decay_rate`` get ``f = inf`` and are rejected by the line search, so the
decay-rate constraint holds at every iterate. Restarts from perturbed starts keep the best.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from softarm.synthesis.bmi import SynthesisResult
from softarm.synthesis.hinf_norm import hinf_norm
from softarm.synthesis.plant import RegulatorPlant, check_mask


class _Objective:
    def __init__(self, plant: RegulatorPlant, mask: np.ndarray, decay_rate: float, rtol: float):
        self.plant, self.mask, self.decay = plant, mask, decay_rate
        self.rows, self.cols = np.nonzero(mask)
        self.rtol = rtol
        self.evals = 0

    def K(self, k):
        K = np.zeros(self.mask.shape)
        K[self.rows, self.cols] = k
        return K

    def __call__(self, k):
        """Return (f, grad) ; f = inf when the decay-rate constraint is violated."""
        self.evals += 1
        p = self.plant
        K = self.K(k)
        Acl, B1, Ccl, D11 = p.closed_loop(K)
        if float(np.max(np.linalg.eigvals(Acl).real)) >= -self.decay:
            return np.inf, None
        try:
            res = hinf_norm(Acl, B1, Ccl, D11, rtol=self.rtol)
        except ValueError:
            return np.inf, None
        w = res.omega_peak
        if not np.isfinite(w):
            return res.gamma, np.zeros_like(k)
        n = p.n
        Zm = 1j * w * np.eye(n) - Acl
        X = np.linalg.solve(Zm, np.hstack([B1, p.B2]))
        G = Ccl @ X[:, :B1.shape[1]] + D11
        U, s, Vh = np.linalg.svd(G)
        u, v = U[:, 0], Vh[0].conj()
        xv = X[:, :B1.shape[1]] @ v  # R B1 v, shape (n,)
        lh = u.conj() @ (p.D12 + Ccl @ X[:, B1.shape[1]:])  # u^H (D12 + Ccl R B2), (nu,)
        gradK = np.real(np.outer(lh, xv))
        return float(max(res.gamma, s[0])), gradK[self.rows, self.cols]


def _wolfe(fun, x, f, g, d, c1=1e-4, c2=0.9, max_steps=40):
    """Weak Wolfe line search for nonsmooth f (bisection/doubling). Returns (t, x, f, g)."""
    lo, hi, t = 0.0, np.inf, 1.0
    gd = float(g @ d)
    for _ in range(max_steps):
        xn = x + t * d
        fn, gn = fun(xn)
        if not np.isfinite(fn) or fn > f + c1 * t * gd:
            hi = t
        elif float(gn @ d) < c2 * gd:
            lo = t
        else:
            return t, xn, fn, gn
        t = 0.5 * (lo + hi) if np.isfinite(hi) else 2.0 * lo
        if np.isfinite(hi) and hi - lo < 1e-14 * max(1.0, hi):
            break
    return 0.0, x, f, g


def _bfgs(fun, k0, max_iter, tol, deadline):
    f, g = fun(k0)
    if not np.isfinite(f):
        raise ValueError("quasi-Newton start point violates the stability/decay constraint")
    k = k0.copy()
    H = np.eye(k.size) / max(1.0, float(np.linalg.norm(g)))
    hist = [f]
    for _ in range(max_iter):
        d = -H @ g
        if float(g @ d) >= 0:
            H = np.eye(k.size) / max(1.0, float(np.linalg.norm(g)))
            d = -H @ g
        t, kn, fn, gn = _wolfe(fun, k, f, g, d)
        if t == 0.0:
            break
        s, y = kn - k, gn - g
        sy = float(s @ y)
        k, f_old, f, g = kn, f, fn, gn
        hist.append(f)
        if sy > 1e-16 * float(np.linalg.norm(s) * np.linalg.norm(y)):
            rho = 1.0 / sy
            Hy = H @ y
            H = H - rho * (np.outer(s, Hy) + np.outer(Hy, s)) + \
                (rho * rho * float(y @ Hy) + rho) * np.outer(s, s)
        if f_old - f < tol * f and np.linalg.norm(s) < 1e-8 * max(1.0, np.linalg.norm(k)):
            break
        if time.perf_counter() > deadline:
            break
    return k, f, hist


def quasi_newton(plant: RegulatorPlant, mask: np.ndarray, K0: np.ndarray,
                 decay_rate: float = 0.0, restarts: int = 3, max_iter: int = 300,
                 tol: float = 1e-7, time_limit_s: float = 120.0, seed: int = 0,
                 perturbation: float = 0.1, verbose: bool = False) -> SynthesisResult:
    """Structured H-inf synthesis by nonsmooth BFGS on the true closed-loop norm.

    Parameters
    ----------
    plant : regulator plant (2.8); mask : (nu, n) bool sparsity of K.
    K0 : (nu, n) start with ``spectral abscissa(A + B2 K0) < -decay_rate`` (e.g. the output of
        the Section 2.1.4 initialization or of Algorithms 1-3); projected on the mask.
    decay_rate : alpha in 1/s; every iterate keeps all closed-loop poles left of -alpha.
    restarts : extra runs from ``K_best * (1 + perturbation * N(0, 1))`` (entry-wise).
    time_limit_s : wall-clock budget for all runs.

    Returns a SynthesisResult whose ``gamma_certified`` is re-certified by Hamiltonian
    bisection (``P`` is empty: this method needs no Lyapunov matrix; ``gamma_lmi`` = nan).
    """
    t0 = time.perf_counter()
    work = plant.reduced()
    work.check_stabilizable(alpha=decay_rate)
    mask = check_mask(work, mask, alpha=decay_rate)
    fun = _Objective(work, mask, decay_rate, rtol=1e-9)
    k0 = np.asarray(K0, dtype=float)[mask]
    deadline = t0 + time_limit_s
    rng = np.random.default_rng(seed)
    best_k, best_f, history = None, np.inf, []
    starts = [k0]
    run = 0
    while starts:
        ks = starts.pop(0)
        f_start, _ = fun(ks)
        if not np.isfinite(f_start):
            if run == 0:
                raise ValueError("quasi_newton: K0 does not satisfy the decay-rate/stability "
                                 f"constraint (alpha = {decay_rate} 1/s)")
            run += 1
            continue
        k, f, hist = _bfgs(fun, ks, max_iter, tol, deadline)
        history += [{"iteration": len(history) + i, "step": f"run{run}", "gamma": h}
                    for i, h in enumerate(hist)]
        if verbose:
            print(f"[quasi_newton] run {run}: {hist[0]:.5f} -> {f:.5f} in {len(hist) - 1} "
                  f"steps ({fun.evals} norm evaluations, "
                  f"{time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
        if f < best_f:
            best_k, best_f = k, f
        run += 1
        if run <= restarts and time.perf_counter() < deadline:
            starts.append(best_k * (1.0 + perturbation * rng.standard_normal(best_k.size)))
    K = fun.K(best_k)
    norm = hinf_norm(*work.closed_loop(K))
    return SynthesisResult("quasi_newton", K, np.empty((0, 0)), norm.gamma, float("nan"), norm,
                           len(history), time.perf_counter() - t0, decay_rate, history, True)
