"""The two convex half-steps of the BMI (2.10) and the LMIs of the initialization (2.11).

BMI (2.10), bounded-real lemma with ``Acl = A + B2 K``, ``Ccl = C1 + D12 K``::

    M(P, K, gamma) = [[Acl^T P + P Acl, P B1,      Ccl^T   ],
                      [B1^T P,          -gamma I,  D11^T   ],
                      [Ccl,             D11,       -gamma I]]  <  0,   P > 0.

* K-step (P fixed): an LMI in (K, gamma). Solved by ``k_step`` with a purpose-built primal
  barrier (interior-point) method: every free entry k_rc of K enters M as the rank-2 term
  ``a_r e_c^T + e_c a_r^T`` with ``a_r = [P B2 e_r; 0; D12 e_r]``, so the Newton system is
  assembled from one ``M^-1 [P B2; 0; D12]`` product instead of m^2 dense traces. At N = 40
  (M is 240 x 240 after removing zero disturbance columns, 236 free entries) a K-step takes
  about a second. ``k_step_cvxpy`` states the same LMI in cvxpy (solver chosen by size) for
  cross-checks on small plants. Box constraints give the gain bound and Algorithm 3's
  ``|Delta K| <= eps_1`` of (2.12).
* P-step (K fixed): the optimal gamma is the closed-loop H-inf norm (certified by
  ``hinf_norm``), and P comes from the H-inf Riccati equation at ``gamma (1 + margin)``
  (``p_step``); ``p_step_sdp`` is the direct SDP, for small plants only.

Every returned point is re-checked: the largest eigenvalue of M at the returned (P, K, gamma)
is computed and must be negative; a failure raises instead of returning a bad gain.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from softarm.synthesis.hinf_norm import NormResult, hinf_norm
from softarm.synthesis.plant import RegulatorPlant

# ----------------------------------------------------------------------------- the LMI (2.10)

def lmi_matrix(plant: RegulatorPlant, P: np.ndarray, K: np.ndarray, gamma: float) -> np.ndarray:
    """The symmetric matrix M(P, K, gamma) of (2.10); shape (n + nw + nz, n + nw + nz)."""
    Acl, B1, Ccl, D11 = plant.closed_loop(K)
    nw, nz = B1.shape[1], Ccl.shape[0]
    PA = P @ Acl
    M = np.block([
        [PA + PA.T, P @ B1, Ccl.T],
        [B1.T @ P, -gamma * np.eye(nw), D11.T],
        [Ccl, D11, -gamma * np.eye(nz)],
    ])
    return 0.5 * (M + M.T)


def lmi_max_eig(plant: RegulatorPlant, P, K, gamma) -> float:
    """Largest eigenvalue of M(P, K, gamma) (2.10); negative means (P, K, gamma) is feasible."""
    return float(np.linalg.eigvalsh(lmi_matrix(plant, P, K, gamma))[-1])


def _is_neg_def(M: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(-M)
        return True
    except np.linalg.LinAlgError:
        return False


def lmi_gamma(plant: RegulatorPlant, P: np.ndarray, K: np.ndarray, rtol: float = 1e-7,
              gamma_max: float = 1e8) -> float:
    """Smallest gamma with M(P, K, gamma) < 0 in (2.10) for fixed P and K (bisection).

    Returns ``inf`` when no gamma works (P does not certify stability of A + B2 K).
    """
    Acl = plant.A + plant.B2 @ K
    if not _is_neg_def(P @ Acl + Acl.T @ P) or not _is_neg_def(-P):
        return np.inf
    lo = float(np.linalg.norm(plant.D11, 2))
    hi = max(2.0 * lo, 1.0)
    while not _is_neg_def(lmi_matrix(plant, P, K, hi)):
        hi *= 2.0
        if hi > gamma_max:
            return np.inf
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _is_neg_def(lmi_matrix(plant, P, K, mid)):
            hi = mid
        else:
            lo = mid
    return hi


# ----------------------------------------------------------------------------- P-step

@dataclass(frozen=True)
class PStep:
    """Result of the P-step: ``P`` (n, n) > 0 satisfying (2.10) at ``gamma_lmi``;
    ``norm`` is the certified closed-loop norm (the optimal gamma for this K);
    ``lmi_max_eig`` the re-check (negative)."""

    P: np.ndarray
    gamma_lmi: float
    norm: NormResult
    lmi_max_eig: float


def riccati_P(plant: RegulatorPlant, K: np.ndarray, gamma: float, eps: float = 1e-7,
              which: str = "central", theta: float = 0.5) -> np.ndarray:
    """P from the H-inf (bounded-real) Riccati equation of the closed loop at level gamma.

    With ``X = gamma P`` and ``R = gamma^2 I - D11^T D11`` the Schur complement of (2.10) is
    ``F(X) = Acl^T X + X Acl + Ccl^T Ccl + (X B1 + Ccl^T D11) R^-1 (B1^T X + D11^T Ccl)``;
    ``F(X) = -eps s I`` (s = scale of Ccl^T Ccl) has a minimal (stabilizing) solution X_- and a
    maximal (anti-stabilizing) solution X_+, and every X_- <= X <= X_+ on the segment between
    them satisfies (2.10) strictly. ``which``: ``"minimal"`` returns X_-/gamma (tight in all n
    directions, which locks the next K-step: the current K is then already K-step optimal),
    ``"central"`` returns (X_- + theta (X_+ - X_-)) / gamma, theta in (0, 1) (0.5: the
    midpoint), an interior point like the one an interior-point SDP solver returns. Raises ValueError if no stabilizing solution exists (gamma too small).
    """
    Acl, B1, Ccl, D11 = plant.closed_loop(K)
    R = gamma**2 * np.eye(B1.shape[1]) - D11.T @ D11
    if np.min(np.linalg.eigvalsh(R)) <= 0:
        raise ValueError(f"gamma = {gamma} is not above ||D11|| = "
                         f"{np.linalg.norm(D11, 2)}: no Riccati solution")
    Q = Ccl.T @ Ccl
    Q = Q + eps * max(1.0, float(np.max(np.abs(Q)))) * np.eye(plant.n)
    S = Ccl.T @ D11
    try:
        Xm = sla.solve_continuous_are(Acl, B1, Q, -R, s=S)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"H-inf Riccati equation has no stabilizing solution at gamma = "
                         f"{gamma}: {exc}") from exc
    Xm = 0.5 * (Xm + Xm.T)
    if not np.all(np.isfinite(Xm)) or np.min(np.linalg.eigvalsh(Xm)) <= 0:
        raise ValueError(f"H-inf Riccati solution at gamma = {gamma} is not positive definite")
    if which == "minimal":
        return Xm / gamma
    if which != "central":
        raise ValueError(f"which must be 'minimal' or 'central', got {which!r}")
    try:
        # -F(X) = 0 written for scipy: A' = -Acl, Q' = -Q; its stabilizing solution is X_+.
        Xp = sla.solve_continuous_are(-Acl, B1, -Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return Xm / gamma
    Xp = 0.5 * (Xp + Xp.T)
    if not np.all(np.isfinite(Xp)) or np.min(np.linalg.eigvalsh(Xp - Xm)) < 0:
        return Xm / gamma
    return (Xm + theta * (Xp - Xm)) / gamma


def p_step(plant: RegulatorPlant, K: np.ndarray, margin: float = 1e-2,
           norm: NormResult | None = None, which: str = "central") -> PStep:
    """P-step of (2.10) for fixed K: gamma = certified closed-loop norm (the P-step optimum),
    P from the Riccati equation at ``gamma (1 + margin)`` (see ``riccati_P``), re-checked
    against the LMI (the level is raised if the re-check fails)."""
    if norm is None:
        norm = hinf_norm(*plant.closed_loop(K))
    g = norm.gamma * (1.0 + margin)
    last = None
    # theta: where P sits between the minimal and maximal Riccati solutions; lightly damped
    # loops make X_+ huge and the midpoint fails the re-check in rounding, so move toward X_-.
    thetas = (0.5, 0.1, 0.01, 1e-3, 0.0) if which == "central" else (0.0,)
    for _ in range(6):
        for eps in (1e-7, 1e-9):
            for theta in thetas:
                try:
                    P = riccati_P(plant, K, g, eps, "central" if theta > 0 else "minimal",
                                  theta)
                except ValueError as exc:
                    last = exc
                    break
                top = lmi_max_eig(plant, P, K, g)
                if top < 0:
                    return PStep(P, g, norm, top)
                last = ValueError(f"LMI re-check failed (max eigenvalue {top:.3e})")
        g *= 1.0 + 4.0 * margin
    raise ValueError(f"P-step failed for gamma near {norm.gamma}: {last}")


def p_step_sdp(plant: RegulatorPlant, K: np.ndarray, solver: str | None = None):
    """Direct SDP P-step: minimize gamma over P > 0 in (2.10) with K fixed (cvxpy).

    For small plants only (the SDP grows as n^2 variables). Returns ``(P, gamma)``.
    """
    import cvxpy as cp

    Acl, B1, Ccl, D11 = plant.closed_loop(K)
    n, nw, nz = plant.n, B1.shape[1], Ccl.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    M = cp.bmat([[Acl.T @ P + P @ Acl, P @ B1, Ccl.T],
                 [B1.T @ P, -g * np.eye(nw), D11.T],
                 [Ccl, D11, -g * np.eye(nz)]])
    tol = 1e-7
    cons = [0.5 * (M + M.T) << -tol * np.eye(n + nw + nz), P >> tol * np.eye(n)]
    prob = cp.Problem(cp.Minimize(g), cons)
    prob.solve(solver=solver or choose_solver(n + nw + nz, n * (n + 1) // 2))
    if P.value is None:
        raise ValueError(f"P-step SDP failed: status {prob.status}")
    return 0.5 * (P.value + P.value.T), float(g.value)


def choose_solver(lmi_rows: int, n_vars: int) -> str:
    """cvxpy solver by size: Clarabel for small SDPs (fast, accurate; memory grows as
    (rows^2/2)^2), CVXOPT for larger blocks with few variables; MOSEK when licensed."""
    import os

    import cvxpy as cp

    installed = cp.installed_solvers()
    licence = os.environ.get("MOSEKLM_LICENSE_FILE") or os.path.expanduser("~/mosek/mosek.lic")
    if "MOSEK" in installed and os.path.exists(licence):
        return "MOSEK"
    if lmi_rows <= 60 and "CLARABEL" in installed:
        return "CLARABEL"
    if "CVXOPT" in installed:
        return "CVXOPT"
    return "CLARABEL"


# ----------------------------------------------------------------------------- K-step

@dataclass(frozen=True)
class KStep:
    """Result of the K-step: ``K`` (nu, n) with the mask's sparsity exactly, ``gamma_lmi``
    such that (2.10) holds at (P, K, gamma_lmi), ``lmi_max_eig`` the re-check (negative),
    ``newton_steps`` total barrier Newton iterations."""

    K: np.ndarray
    gamma_lmi: float
    lmi_max_eig: float
    newton_steps: int


class _KLMI:
    """Affine matrix function M(k, y) = F0 + sum_i k_i (a_i b_i^T + b_i a_i^T) + sum_j y_j
    diag(d_j) with a_i = alpha[:, r_i], b_i = e_{c_i}; the K-step LMI in barrier form."""

    def __init__(self, F0, alpha, rows, cols, diags):
        self.F0, self.alpha, self.rows, self.cols = F0, alpha, rows, cols
        self.diags = diags  # shape (ny, T)

    def value(self, k, y):
        T = self.F0.shape[0]
        # M = F0 + U + U^T with U[:, c_i] += k_i alpha[:, r_i]
        U = np.zeros((T, T))
        np.add.at(U, (slice(None), self.cols), self.alpha[:, self.rows] * k)
        M = self.F0 + U + U.T
        M[np.diag_indices(T)] += self.diags.T @ y
        return M

    def derivatives(self, W):
        """Gradient and Hessian of -logdet(-M) given W = (-M)^-1."""
        r, c = self.rows, self.cols
        Wa = W @ self.alpha  # (T, nu)
        aWa = self.alpha.T @ Wa  # (nu, nu)
        g_k = 2.0 * Wa[c, r]
        Gba = Wa[np.ix_(c, r)]
        H_kk = 2.0 * (Gba * Gba.T) + 2.0 * (aWa[np.ix_(r, r)] * W[np.ix_(c, c)])
        g_y = self.diags @ np.diag(W)
        W2 = W * W
        H_yy = self.diags @ W2 @ self.diags.T
        H_ky = np.empty((r.size, self.diags.shape[0]))
        for j, d in enumerate(self.diags):
            WDWa = W @ (d[:, None] * Wa)
            H_ky[:, j] = 2.0 * WDWa[c, r]
        g = np.concatenate([g_k, g_y])
        H = np.block([[H_kk, H_ky], [H_ky.T, H_yy]])
        return g, H


def _box_terms(x, lo, hi):
    """-sum log(x - lo) - sum log(hi - x) for finite bounds: value, gradient, Hessian diag."""
    v, g, h = 0.0, np.zeros_like(x), np.zeros_like(x)
    fl, fh = np.isfinite(lo), np.isfinite(hi)
    if np.any(fl):
        s = x[fl] - lo[fl]
        if np.any(s <= 0):
            return np.inf, g, h
        v -= np.sum(np.log(s))
        g[fl] -= 1.0 / s
        h[fl] += 1.0 / s**2
    if np.any(fh):
        s = hi[fh] - x[fh]
        if np.any(s <= 0):
            return np.inf, g, h
        v -= np.sum(np.log(s))
        g[fh] += 1.0 / s
        h[fh] += 1.0 / s**2
    return v, g, h


def _barrier_minimize(lmi: _KLMI, x0, c, lo, hi, gap_tol, stop_below=None, max_newton=2000):
    """Minimize c^T x s.t. M(x) < 0 and lo < x < hi by the primal log-barrier method.

    ``x`` stacks (k, y). Returns (x, newton_steps, converged). ``stop_below``: stop as soon
    as c^T x < stop_below (used by phase I).
    """
    m = lmi.rows.size
    T = lmi.F0.shape[0]
    nu_bar = T + int(np.sum(np.isfinite(lo)) + np.sum(np.isfinite(hi)))

    def phi(x, t):
        M = lmi.value(x[:m], x[m:])
        try:
            Lc = np.linalg.cholesky(-M)
        except np.linalg.LinAlgError:
            return np.inf, None
        vb, _, _ = _box_terms(x, lo, hi)
        if not np.isfinite(vb):
            return np.inf, None
        return t * (c @ x) - 2.0 * np.sum(np.log(np.diag(Lc))) + vb, Lc

    x = np.array(x0, dtype=float)
    f, Lc = phi(x, 1.0)
    if not np.isfinite(f):
        raise ValueError("barrier start point is not strictly feasible")
    obj0 = abs(c @ x) + 1e-3
    t = nu_bar / obj0
    steps = 0
    while True:
        # centering by damped Newton
        for _ in range(60):
            f, Lc = phi(x, t)
            Linv = sla.solve_triangular(Lc, np.eye(T), lower=True)
            W = Linv.T @ Linv
            g, H = lmi.derivatives(W)
            _, gb, hb = _box_terms(x, lo, hi)
            g = g + gb + t * c
            H = H + np.diag(hb)
            # Jacobi-scaled Newton system (the entries of K differ in scale by decades)
            dh = 1.0 / np.sqrt(np.maximum(np.diag(H), 1e-300))
            Hs = H * dh[:, None] * dh[None, :]
            Hs[np.diag_indices_from(Hs)] += 1e-13
            try:
                with warnings.catch_warnings():
                    # ill-conditioning is expected near the optimum; the step is line-searched
                    warnings.simplefilter("ignore", sla.LinAlgWarning)
                    dx = -dh * sla.solve(Hs, dh * g, assume_a="pos", check_finite=False)
            except (np.linalg.LinAlgError, ValueError):
                dx = -dh * np.linalg.lstsq(Hs, dh * g, rcond=None)[0]
            dec2 = float(-g @ dx)
            steps += 1
            if dec2 < 1e-9:
                break
            s = 1.0
            while s > 1e-12:
                fn, _ = phi(x + s * dx, t)
                if fn <= f - 0.25 * s * dec2:
                    break
                s *= 0.5
            if s <= 1e-12:
                break
            x = x + s * dx
            if stop_below is not None and c @ x < stop_below:
                return x, steps, True
            if steps >= max_newton:
                return x, steps, False
        if nu_bar / t < gap_tol:
            return x, steps, True
        if stop_below is not None and nu_bar / t < 1e-10 * max(1.0, abs(c @ x)):
            return x, steps, True
        t *= 20.0


def _interior(k, lo, hi, inner):
    """Move k strictly inside the box (lo, hi): midpoint for closed boxes, nudge otherwise."""
    k = k.copy()
    on_edge = (k <= lo) | (k >= hi)
    k[inner & on_edge] = 0.5 * (lo + hi)[inner & on_edge]
    only_lo = np.isfinite(lo) & ~inner & (k <= lo)
    k[only_lo] = lo[only_lo] + 1e-9 * (1.0 + np.abs(lo[only_lo]))
    only_hi = np.isfinite(hi) & ~inner & (k >= hi)
    k[only_hi] = hi[only_hi] - 1e-9 * (1.0 + np.abs(hi[only_hi]))
    return k


def k_step(plant: RegulatorPlant, P: np.ndarray, mask: np.ndarray, K0: np.ndarray,
           gain_bound: float | None = None, center: np.ndarray | None = None,
           radius: float | None = None, rtol: float = 1e-6) -> KStep:
    """K-step of (2.10): minimize gamma over K with the sparsity ``mask`` for fixed P.

    Parameters
    ----------
    plant : the (reduced) regulator plant (2.8).
    P : (n, n) positive definite, fixed.
    mask : (nu, n) bool; entries of K outside it are exactly zero.
    K0 : (nu, n) start (projected on the mask; a phase-I search runs if it is not feasible).
    gain_bound : optional bound ``|K_ij| <= gain_bound`` (same units as K).
    center, radius : optional trust region ``|K_ij - center_ij| <= radius``, the
        ``||Delta K|| < eps_1`` of Algorithm 3 (2.12) with the entry-wise (L-inf) norm.
    rtol : relative accuracy of gamma.

    Raises ValueError if no K with the mask satisfies (2.10) with this P.
    """
    mask = np.asarray(mask, dtype=bool)
    rows, cols = np.nonzero(mask)
    m = rows.size
    Acl0, B1, C1, D11 = plant.A, plant.B1, plant.C1, plant.D11
    n, nw, nz = plant.n, B1.shape[1], C1.shape[0]
    T = n + nw + nz
    PA = P @ Acl0
    F0 = np.block([[PA + PA.T, P @ B1, C1.T],
                   [B1.T @ P, np.zeros((nw, nw)), D11.T],
                   [C1, D11, np.zeros((nz, nz))]])
    F0 = 0.5 * (F0 + F0.T)
    alpha = np.vstack([P @ plant.B2, np.zeros((nw, plant.nu)), plant.D12])
    e_gamma = np.concatenate([np.zeros(n), np.ones(nw + nz)])
    lo_k = np.full(m, -np.inf)
    hi_k = np.full(m, np.inf)
    if gain_bound is not None:
        if gain_bound <= 0:
            raise ValueError(f"gain_bound must be > 0, got {gain_bound}")
        lo_k, hi_k = np.maximum(lo_k, -gain_bound), np.minimum(hi_k, gain_bound)
    if radius is not None:
        if radius <= 0 or center is None:
            raise ValueError(f"trust region needs center and radius > 0, got {radius}")
        cvec = np.asarray(center, dtype=float)[rows, cols]
        lo_k, hi_k = np.maximum(lo_k, cvec - radius), np.minimum(hi_k, cvec + radius)
    if np.any(lo_k >= hi_k):
        raise ValueError("gain bound and trust region leave no admissible K")
    k0 = np.clip(np.asarray(K0, dtype=float)[rows, cols], lo_k, hi_k)
    inner = np.isfinite(lo_k) & np.isfinite(hi_k)
    with np.errstate(invalid="ignore"):
        k0 = _interior(k0, lo_k, hi_k, inner)

    # Find a strictly feasible gamma for k0; else phase I.
    lmi = _KLMI(F0, alpha, rows, cols, -e_gamma[None, :])
    dnorm = float(np.linalg.norm(D11, 2))
    g0, steps = None, 0
    K_start = np.zeros_like(mask, dtype=float)
    K_start[rows, cols] = k0
    g_tight = lmi_gamma(plant, P, K_start, rtol=1e-3)
    # start well inside: the gamma blocks get slack, so the barrier begins near its centre
    g = 1.5 * g_tight if np.isfinite(g_tight) else max(1.0, 2.0 * dnorm)
    for _ in range(40):
        if _is_neg_def(lmi.value(k0, np.array([g]))):
            g0 = g
            break
        g *= 4.0
    if g0 is None:
        # phase I: with gamma fixed large, minimize s subject to M(k) - s I < 0.
        g_big = max(1e6, 1e3 * g)
        M0 = lmi.value(k0, np.array([g_big]))
        s0 = float(np.linalg.eigvalsh(M0)[-1]) + 1.0 + 1e-3 * abs(np.linalg.eigvalsh(M0)[-1])
        lmi1 = _KLMI(F0 - g_big * np.diag(e_gamma), alpha, rows, cols, -np.ones((1, T)))
        scale = max(1.0, abs(s0))
        x, st, _ = _barrier_minimize(lmi1, np.concatenate([k0, [s0]]), np.r_[np.zeros(m), 1.0],
                                     np.r_[lo_k, -scale], np.r_[hi_k, np.inf], 1e-9 * scale,
                                     stop_below=-1e-6 * scale)
        steps += st
        if x[-1] >= 0:
            raise ValueError(f"K-step infeasible: no K with this mask satisfies (2.10) for the "
                             f"given P (phase I ended at max eigenvalue {x[-1]:.3e} >= 0)")
        k0 = x[:m]
        g0 = g_big
    x, st, _converged = _barrier_minimize(lmi, np.r_[k0, g0], np.r_[np.zeros(m), 1.0],
                                  np.r_[lo_k, -np.inf], np.r_[hi_k, np.inf],
                                  gap_tol=rtol * max(dnorm, 1e-3))
    steps += st
    K = np.zeros_like(mask, dtype=float)
    K[rows, cols] = x[:m]
    gamma = float(x[m])
    top = lmi_max_eig(plant, P, K, gamma)
    # The barrier iterate is interior by Cholesky; an eigenvalue test can still round to
    # +1e-13 on a matrix with entries ~1e4. Back gamma off until the re-check passes.
    for i in range(12):
        if top < 0:
            break
        gamma *= 1.0 + 1e-7 * 4.0**i
        top = lmi_max_eig(plant, P, K, gamma)
    if not top < 0:
        raise ValueError(f"K-step re-check failed: max eigenvalue of (2.10) is {top:.3e}")
    return KStep(K, gamma, top, steps)


def k_step_unstructured(plant: RegulatorPlant, P: np.ndarray, rtol: float = 1e-9) -> KStep:
    """Exact K-step of (2.10) with K unconstrained, in closed form (no SDP).

    With ``X = gamma P``, ``R = gamma^2 I - D11^T D11`` and ``W = I + D11 R^-1 D11^T``, the
    Schur complement of (2.10) is quadratic in K:
    ``F(K) = F0 + K^T L + L^T K + K^T G K`` with ``G = D12^T W D12`` and
    ``L = B2^T X + D12^T W C1 + D12^T D11 R^-1 B1^T X``. If G > 0 it is minimized in the
    matrix (Loewner) order by ``K* = -G^-1 L``, so the optimal gamma is the smallest gamma with
    ``F0 - L^T G^-1 L < 0``, found by bisection (each test an n x n Cholesky). Raises ValueError
    if G is singular (D12 without full column rank) or no gamma works for this P.
    """
    A, B1, B2, C1, D11, D12 = plant.A, plant.B1, plant.B2, plant.C1, plant.D11, plant.D12
    dn = float(np.linalg.norm(D11, 2))

    def parts(g):
        X = g * P
        R = g * g * np.eye(B1.shape[1]) - D11.T @ D11
        Ri = np.linalg.inv(R)
        W = np.eye(C1.shape[0]) + D11 @ Ri @ D11.T
        G = D12.T @ W @ D12
        L = B2.T @ X + D12.T @ W @ C1 + D12.T @ D11 @ Ri @ B1.T @ X
        XB = X @ B1
        F0 = X @ A + A.T @ X + C1.T @ W @ C1 + XB @ Ri @ XB.T
        F0 = F0 + XB @ Ri @ D11.T @ C1 + (XB @ Ri @ D11.T @ C1).T
        Ks = -np.linalg.solve(G, L)
        F = F0 - L.T @ np.linalg.solve(G, L)
        return 0.5 * (F + F.T), Ks, G

    g_hi = max(2.0 * dn, 1.0)
    _, _, G = parts(g_hi)
    if np.min(np.linalg.eigvalsh(0.5 * (G + G.T))) <= 1e-12 * max(1.0, np.abs(G).max()):
        raise ValueError("D12^T W D12 is singular: the closed-form unstructured K-step needs "
                         "D12 with full column rank")
    for _ in range(60):
        if _is_neg_def(parts(g_hi)[0]):
            break
        g_hi *= 2.0
    else:
        raise ValueError("unstructured K-step infeasible: no gamma satisfies (2.10) with this P")
    lo = dn
    while g_hi - lo > rtol * g_hi:
        mid = 0.5 * (lo + g_hi)
        if _is_neg_def(parts(mid)[0]):
            g_hi = mid
        else:
            lo = mid
    g = g_hi * (1.0 + 10 * rtol)
    K = parts(g)[1]
    top = lmi_max_eig(plant, P, K, g)
    if not top < 0:
        raise ValueError(f"unstructured K-step re-check failed: max eigenvalue {top:.3e}")
    return KStep(K, g, top, 0)


def k_step_cvxpy(plant: RegulatorPlant, P: np.ndarray, mask: np.ndarray,
                 solver: str | None = None, gain_bound: float | None = None):
    """The K-step LMI (2.10) stated directly in cvxpy (for cross-checks; small plants).

    Returns ``(K, gamma)`` with K (nu, n) zero outside ``mask``.
    """
    import cvxpy as cp

    mask = np.asarray(mask, dtype=bool)
    n, nw, nz = plant.n, plant.B1.shape[1], plant.C1.shape[0]
    Kv = cp.Variable((plant.nu, n))
    g = cp.Variable()
    Acl = plant.A + plant.B2 @ Kv
    Ccl = plant.C1 + plant.D12 @ Kv
    M = cp.bmat([[Acl.T @ P + P @ Acl, P @ plant.B1, Ccl.T],
                 [plant.B1.T @ P, -g * np.eye(nw), plant.D11.T],
                 [Ccl, plant.D11, -g * np.eye(nz)]])
    cons = [0.5 * (M + M.T) << -1e-8 * np.eye(n + nw + nz),
            cp.multiply(~mask, Kv) == 0]
    if gain_bound is not None:
        cons.append(cp.abs(Kv) <= gain_bound)
    prob = cp.Problem(cp.Minimize(g), cons)
    prob.solve(solver=solver or choose_solver(n + nw + nz, int(mask.sum())))
    if Kv.value is None:
        raise ValueError(f"K-step SDP failed: status {prob.status}")
    return np.where(mask, Kv.value, 0.0), float(g.value)


# ----------------------------------------------------------------------------- (2.11) and the
# unstructured optimum

def stabilizability_P0(plant: RegulatorPlant, method: str = "riccati",
                       solver: str | None = None) -> np.ndarray:
    """Initial P_0 from the controllability (stabilizability) LMI (2.11).

    (2.11) is read in the standard form ``A Q + Q A^T - B2 B2^T < 0``, ``Q > 0`` (Boyd et al.
    1994); with ``P_0 = Q^-1`` it is ``A^T P_0 + P_0 A - P_0 B2 B2^T P_0 < 0``, which makes
    ``K = -B2^T P_0`` stabilizing and the first K-step feasible. ``method="riccati"`` solves it
    as the Riccati equation ``= -I`` (any n); ``method="sdp"`` solves the LMI in Q with cvxpy
    (small n; minimizes trace Q with Q >= I). Both are re-checked. Returns P_0 (n, n).
    """
    plant.check_stabilizable()
    A, B = plant.A, plant.B2
    n = plant.n
    if method == "riccati":
        P0 = sla.solve_continuous_are(A, B, np.eye(n), np.eye(B.shape[1]))
    elif method == "sdp":
        import cvxpy as cp

        Q = cp.Variable((n, n), symmetric=True)
        L = A @ Q + Q @ A.T - B @ B.T
        prob = cp.Problem(cp.Minimize(cp.trace(Q)),
                          [0.5 * (L + L.T) << -1e-6 * np.eye(n), Q >> np.eye(n)])
        prob.solve(solver=solver or choose_solver(n, n * (n + 1) // 2))
        if Q.value is None:
            raise ValueError(f"(2.11) SDP failed: status {prob.status}")
        P0 = np.linalg.inv(0.5 * (Q.value + Q.value.T))
    else:
        raise ValueError(f"method must be 'riccati' or 'sdp', got {method!r}")
    P0 = 0.5 * (P0 + P0.T)
    R = A.T @ P0 + P0 @ A - P0 @ B @ B.T @ P0
    if np.max(np.linalg.eigvalsh(R)) >= 0 or np.min(np.linalg.eigvalsh(P0)) <= 0:
        raise ValueError("(2.11) re-check failed: P_0 does not satisfy the LMI")
    return P0


def unstructured_optimum_sdp(plant: RegulatorPlant, solver: str | None = None):
    """Optimal unstructured state-feedback H-inf level (convex, the reference lower bound).

    With ``Y = P^-1`` and ``L = K Y`` the congruence of (2.10) by diag(Y, I, I) is an LMI:
    ``[[He(A Y + B2 L), B1, (C1 Y + D12 L)^T], [., -g I, D11^T], [., ., -g I]] < 0``.
    Returns ``(K, gamma_sdp)``; certify K with ``closed_loop_norm``. Small plants only.
    """
    import cvxpy as cp

    n, nw, nz, nu = plant.n, plant.B1.shape[1], plant.C1.shape[0], plant.nu
    Y = cp.Variable((n, n), symmetric=True)
    L = cp.Variable((nu, n))
    g = cp.Variable()
    AY = plant.A @ Y + plant.B2 @ L
    CY = plant.C1 @ Y + plant.D12 @ L
    M = cp.bmat([[AY + AY.T, plant.B1, CY.T],
                 [plant.B1.T, -g * np.eye(nw), plant.D11.T],
                 [CY, plant.D11, -g * np.eye(nz)]])
    prob = cp.Problem(cp.Minimize(g), [0.5 * (M + M.T) << -1e-8 * np.eye(n + nw + nz),
                                       Y >> 1e-6 * np.eye(n)])
    prob.solve(solver=solver or choose_solver(n + nw + nz, n * (n + 1) // 2 + nu * n))
    if Y.value is None:
        raise ValueError(f"unstructured H-inf SDP failed: status {prob.status}")
    K = L.value @ np.linalg.inv(Y.value)
    return K, float(g.value)

