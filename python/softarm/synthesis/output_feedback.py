"""H-infinity static output feedback from the Duan-Yu LMI conditions, Section 2.2.8.

Generalized plant (2.25):

    x' = A x + B1 w + B2 u,   z = C1 x + D11 w + D12 u,   y = C2 x + D21 w + D22 u,

with a static gain u = F y. The Duan-Yu theorem quoted in Section 2.2.8 gives, with full-rank
N_o (Im N_o = Ker [C2 D21]) and N_c (Im N_c = Ker [B2^T D12^T]), LMIs in P1, P2 whose
feasibility at level gamma is necessary for ||S(F, G)||_inf < gamma (printed with gamma = 1). Two
corrections are implemented and documented:

* the second LMI must read A P2 + P2 A^T (the print has A^T P2 + P2 A next to C1 P2);
* for a *static* gain the conditions are sufficient only with P1 P2 = I (rank condition), which
  the print omits; without it they characterize full-order *dynamic* output feedback. We solve
  the coupling by the cone-complementarity linearization (minimize trace(P1 P2) iteratively),
  recover F from the bounded-real lemma with P = P1 fixed (an LMI in F), and then alternate
  P-steps and F-steps. Every returned gamma is certified by an independent closed-loop H-inf
  norm from python-control (``control.linfnorm``, slycot), see :func:`certified_norm`.

The tracking framework (2.26) is built by :func:`tracking_plant`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize

from softarm.synthesis.observer import check_detectable, check_stabilizable


@dataclass(frozen=True)
class GeneralizedPlant:
    """Matrices of (2.25); shapes A (n,n), B1 (n,nw), B2 (n,nu), C1 (nz,n), C2 (ny,n), ..."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    def transformed(self, T: np.ndarray) -> GeneralizedPlant:
        """The same plant in state coordinates x = T xi (static output gains are unchanged)."""
        Ti = np.linalg.inv(T)
        return GeneralizedPlant(Ti @ self.A @ T, Ti @ self.B1, Ti @ self.B2, self.C1 @ T,
                                self.C2 @ T, self.D11, self.D12, self.D21, self.D22)


def tracking_plant(A, B, C, D, variant: str = "error") -> GeneralizedPlant:
    """The tracking framework (2.25)-(2.26) with w = [r, d, n], z = r - y.

    variant="printed": exactly (2.26): B1 = [0 B 0], B2 = B, C1 = -C, C2 = C,
        D11 = [I -D 0], D12 = -D, D21 = [0 D 0], D22 = D (the controller measures y; n enters
        nowhere, although (2.24) subtracts it).
    variant="error": the loop the control law (2.24) u = -K (r - y - n) actually closes: the
        measured signal is the noisy tracking error r - y - n, i.e. C2 = -C,
        D21 = [I -D -I], D22 = -D; then u = F y_m with F = -K_Hinf.
    """
    A, B, C, D = (np.asarray(M, dtype=float) for M in (A, B, C, D))
    n = B.shape[0]
    p = C.shape[0]
    Z = np.zeros((n, p))
    I = np.eye(p)
    B1 = np.hstack([Z, B, Z])                                         # (2.26)
    C1 = -C
    D11 = np.hstack([I, -D, np.zeros((p, p))])
    D12 = -D
    if variant == "printed":
        return GeneralizedPlant(A, B1, B, C1, C, D11, D12, np.hstack([np.zeros((p, p)), D,
                                                                       np.zeros((p, p))]), D)
    if variant == "error":
        return GeneralizedPlant(A, B1, B, C1, -C, D11, D12, np.hstack([I, -D, -I]), -D)
    raise ValueError(f"variant must be 'printed' or 'error', got {variant!r}")


def closed_loop(plant: GeneralizedPlant, F: np.ndarray):
    """(Acl, Bcl, Ccl, Dcl) of the plant with u = F y (handles D22 through (I - F D22)^-1)."""
    F = np.atleast_2d(np.asarray(F, dtype=float))
    nu, ny = plant.B2.shape[1], plant.C2.shape[0]
    if F.shape != (nu, ny):
        raise ValueError(f"F must have shape ({nu}, {ny}), got {F.shape}")
    M = np.linalg.inv(np.eye(nu) - F @ plant.D22)
    FM = M @ F                                       # u = FM (C2 x + D21 w)
    Acl = plant.A + plant.B2 @ FM @ plant.C2
    Bcl = plant.B1 + plant.B2 @ FM @ plant.D21
    Ccl = plant.C1 + plant.D12 @ FM @ plant.C2
    Dcl = plant.D11 + plant.D12 @ FM @ plant.D21
    return Acl, Bcl, Ccl, Dcl


def certified_norm(plant: GeneralizedPlant, F: np.ndarray) -> float:
    """Closed-loop H-inf norm by python-control/slycot (independent of our LMIs); inf if unstable."""
    import control

    Acl, Bcl, Ccl, Dcl = closed_loop(plant, F)
    if np.max(np.linalg.eigvals(Acl).real) >= 0:
        return float("inf")
    return float(control.linfnorm(control.ss(Acl, Bcl, Ccl, Dcl), tol=1e-8)[0])


def _null(M: np.ndarray) -> np.ndarray:
    return sla.null_space(M, rcond=1e-10)


def _check_plant(plant: GeneralizedPlant) -> None:
    check_stabilizable(plant.A, plant.B2)
    check_detectable(plant.A, plant.C2)


def balancing_transform(plant: GeneralizedPlant) -> np.ndarray:
    """Diagonal-like state scaling T from the Gramians of (A, [B1 B2], [C1; C2]) (stable A).

    Badly scaled identified models (A entries 1e-3..4e2, B 1e-4) make the SDP ill-conditioned;
    a balanced realization has equal controllability and observability Gramians. Falls back to
    the identity when A is not Hurwitz.
    """
    A = plant.A
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.eye(A.shape[0])
    Bt = np.hstack([plant.B1, plant.B2])
    Ct = np.vstack([plant.C1, plant.C2])
    Wc = sla.solve_continuous_lyapunov(A, -Bt @ Bt.T)
    Wo = sla.solve_continuous_lyapunov(A.T, -Ct.T @ Ct)
    Lc = np.linalg.cholesky(Wc + 1e-300 * np.eye(len(A)))
    U, s, _ = np.linalg.svd(Lc.T @ Wo @ Lc)
    return Lc @ U @ np.diag(s ** -0.25)


@dataclass(frozen=True)
class SOFResult:
    """Static output-feedback design: gain F (u = F y), LMI bound gamma, certified norm."""

    F: np.ndarray
    gamma_lmi: float
    gamma_certified: float
    gamma_dynamic_lower_bound: float
    coupling_residual: float
    iterations: int


def _lmi_margin(expr, eps):
    n = expr.shape[0]
    return expr << -eps * np.eye(n)


def _duan_yu_constraints(pl: GeneralizedPlant, X, Y, g, eps):
    """The two projected LMIs of the theorem (gamma-scaled) plus [[P1 I]; [I P2]] >= 0."""
    n = pl.A.shape[0]
    nw, nz = pl.B1.shape[1], pl.C1.shape[0]
    No = _null(np.hstack([pl.C2, pl.D21]))
    Nc = _null(np.hstack([pl.B2.T, pl.D12.T]))
    cons = [cp.bmat([[X, np.eye(n)], [np.eye(n), Y]]) >> 0]
    if No.size:
        M1 = cp.bmat([[pl.A.T @ X + X @ pl.A, X @ pl.B1, pl.C1.T],
                      [pl.B1.T @ X, -g * np.eye(nw), pl.D11.T],
                      [pl.C1, pl.D11, -g * np.eye(nz)]])
        To = sla.block_diag(No, np.eye(nz))
        E1 = To.T @ M1 @ To
        cons.append(_lmi_margin(0.5 * (E1 + E1.T), eps))
    if Nc.size:
        M2 = cp.bmat([[pl.A @ Y + Y @ pl.A.T, Y @ pl.C1.T, pl.B1],          # corrected (2.2.8)
                      [pl.C1 @ Y, -g * np.eye(nz), pl.D11],
                      [pl.B1.T, pl.D11.T, -g * np.eye(nw)]])
        Tc = sla.block_diag(Nc, np.eye(nw))
        E2 = Tc.T @ M2 @ Tc
        cons.append(_lmi_margin(0.5 * (E2 + E2.T), eps))
    return cons


def _solve(prob: cp.Problem) -> None:
    """Solve with Clarabel, falling back to SCS; "optimal_inaccurate" is accepted because every
    bound we return is re-verified numerically (:func:`_verified_gamma`) and certified."""
    for solver in ("CLARABEL", "SCS"):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=solver)
        except cp.error.SolverError:
            continue
        if prob.status in ("optimal", "optimal_inaccurate"):
            return
    raise RuntimeError(f"SDP solver failed (status {prob.status})")


def dynamic_lower_bound(plant: GeneralizedPlant, eps: float = 1e-7) -> float:
    """min gamma subject to the Duan-Yu LMIs alone (no rank condition).

    This is the optimal H-inf level of full-order dynamic output feedback, a lower bound for any
    static gain.
    """
    _check_plant(plant)
    pl = plant.transformed(balancing_transform(plant))
    n = pl.A.shape[0]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    prob = cp.Problem(cp.Minimize(g), _duan_yu_constraints(pl, X, Y, g, eps))
    _solve(prob)
    return float(g.value)


def _f_step(pl: GeneralizedPlant, P: np.ndarray, eps: float):
    """min gamma over F with the Lyapunov matrix P fixed (bounded-real LMI, linear in F)."""
    nu, ny = pl.B2.shape[1], pl.C2.shape[0]
    nw, nz = pl.B1.shape[1], pl.C1.shape[0]
    if np.any(pl.D22):
        raise ValueError("F-step needs D22 = 0 (a strictly proper measured path)")
    F = cp.Variable((nu, ny))
    g = cp.Variable()
    Acl = pl.A + pl.B2 @ F @ pl.C2
    Bcl = pl.B1 + pl.B2 @ F @ pl.D21
    Ccl = pl.C1 + pl.D12 @ F @ pl.C2
    Dcl = pl.D11 + pl.D12 @ F @ pl.D21
    M = cp.bmat([[Acl.T @ P + P @ Acl, P @ Bcl, Ccl.T],
                 [Bcl.T @ P, -g * np.eye(nw), Dcl.T],
                 [Ccl, Dcl, -g * np.eye(nz)]])
    prob = cp.Problem(cp.Minimize(g), [_lmi_margin(0.5 * (M + M.T), eps)])
    _solve(prob)
    Fv = np.asarray(F.value)
    return Fv, _verified_gamma(pl, Fv, P, float(g.value))


def _brl_matrix(Acl, Bcl, Ccl, Dcl, P, g) -> np.ndarray:
    nw, nz = Bcl.shape[1], Ccl.shape[0]
    return np.block([[Acl.T @ P + P @ Acl, P @ Bcl, Ccl.T],
                     [Bcl.T @ P, -g * np.eye(nw), Dcl.T],
                     [Ccl, Dcl, -g * np.eye(nz)]])


def _verified_gamma(pl: GeneralizedPlant, F: np.ndarray, P: np.ndarray, g: float) -> float:
    """Smallest tried gamma >= g for which the bounded-real matrix with this P is numerically
    negative definite (and P > 0): a bound that does not rely on the solver's tolerances."""
    Acl, Bcl, Ccl, Dcl = closed_loop(pl, F)
    P = 0.5 * (P + P.T)
    if np.min(np.linalg.eigvalsh(P)) <= 0:
        raise RuntimeError("the Lyapunov matrix from the SDP is not positive definite")
    for k in range(60):
        gk = g * (1 + 1e-9 * 2.0 ** k)
        M = _brl_matrix(Acl, Bcl, Ccl, Dcl, P, gk)
        if np.max(np.linalg.eigvalsh(0.5 * (M + M.T))) < 0:
            return float(gk)
    raise RuntimeError(f"bounded-real LMI not verified near gamma {g:.6g}")


def _p_step(pl: GeneralizedPlant, F: np.ndarray, eps: float):
    """min gamma over P > 0 with F fixed (bounded-real lemma of Section 2.2.8)."""
    Acl, Bcl, Ccl, Dcl = closed_loop(pl, F)
    n = Acl.shape[0]
    nw, nz = Bcl.shape[1], Ccl.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    M = cp.bmat([[Acl.T @ P + P @ Acl, P @ Bcl, Ccl.T],
                 [Bcl.T @ P, -g * np.eye(nw), Dcl.T],
                 [Ccl, Dcl, -g * np.eye(nz)]])
    prob = cp.Problem(cp.Minimize(g), [P >> eps * np.eye(n), _lmi_margin(0.5 * (M + M.T), eps)])
    _solve(prob)
    Pv = np.asarray(P.value)
    return Pv, _verified_gamma(pl, F, Pv, float(g.value))


def hinf_static_output_feedback(plant: GeneralizedPlant, gamma_slack: float = 1.05,
                                ccl_iterations: int = 30, alternations: int = 30,
                                gamma_raises: int = 6, polish: bool = True,
                                eps: float = 1e-7) -> SOFResult:
    """Static H-inf output feedback u = F y by the Duan-Yu conditions with P1 P2 = I.

    1. gamma_dyn = min gamma s.t. the theorem's LMIs (a lower bound, full-order dynamic).
    2. At gamma = gamma_slack * gamma_dyn, cone complementarity: minimize trace(P1_k P2 + P2_k P1)
       subject to the LMIs until ||P1 P2 - I|| is small (P1 = P2^-1); if it stalls, raise gamma
       by 25 % (at most ``gamma_raises`` times) and repeat.
    3. F-step with P = P1 fixed (bounded-real LMI linear in F), then alternate P- and F-steps.
    4. ``polish``: Nelder-Mead on the certified norm over the entries of F, then a final P-step
       so that ``gamma_lmi`` is the bounded-real LMI bound of the returned gain.

    Returns an :class:`SOFResult`; ``gamma_certified`` is the python-control norm of the closed
    loop and is <= gamma_lmi up to solver tolerance. Raises ValueError for an unstabilizable or
    undetectable plant, RuntimeError when no stabilizing static gain is found.
    """
    _check_plant(plant)
    T = balancing_transform(plant)
    pl = plant.transformed(T)
    n = pl.A.shape[0]
    g_dyn = dynamic_lower_bound(plant, eps)
    g_fix = gamma_slack * g_dyn
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, n), symmetric=True)
    resid = np.inf
    it = 0
    for _attempt in range(gamma_raises + 1):
        Xk, Yk = np.eye(n), np.eye(n)
        cons = _duan_yu_constraints(pl, X, Y, g_fix, eps)
        for it in range(1, ccl_iterations + 1):                # cone complementarity
            prob = cp.Problem(cp.Minimize(cp.trace(Xk @ Y + Yk @ X)), cons)
            _solve(prob)
            Xk, Yk = np.asarray(X.value), np.asarray(Y.value)
            Xk, Yk = 0.5 * (Xk + Xk.T), 0.5 * (Yk + Yk.T)
            resid = float(np.linalg.norm(Xk @ Yk - np.eye(n)) / np.sqrt(n))
            if resid < 1e-3:
                break
        if resid < 1e-3:
            break
        g_fix *= 1.25                       # P1 P2 = I not reachable here: relax the level
    best_F, best_g = None, np.inf
    P = Xk
    for _ in range(alternations):
        try:
            F, g_lmi = _f_step(pl, P, eps)
        except RuntimeError:
            break
        if g_lmi < best_g * (1 - 1e-6):
            best_F, best_g = F, g_lmi
        else:
            break
        try:
            P, _ = _p_step(pl, F, eps)
        except RuntimeError:
            break
    if best_F is None:
        raise RuntimeError(f"no stabilizing static output feedback found at gamma {g_fix:.4g} "
                           f"(coupling residual ||P1 P2 - I|| = {resid:.2e})")
    cert = certified_norm(plant, best_F)
    if not np.isfinite(cert):
        raise RuntimeError("the static gain from the LMIs does not stabilize the plant")
    if polish:
        # local descent on the true closed-loop norm (F-P alternation tends to stall), then a
        # P-step LMI at the final gain so the reported bound is again an LMI certificate
        shape = best_F.shape
        res = minimize(lambda f: certified_norm(plant, f.reshape(shape)), best_F.ravel(),
                       method="Nelder-Mead", options={"maxiter": 400 * best_F.size,
                                                      "xatol": 1e-6, "fatol": 1e-9})
        if res.fun < cert:
            try:
                _, g_new = _p_step(pl, res.x.reshape(shape), eps)
                best_F, best_g = res.x.reshape(shape), g_new
                cert = certified_norm(plant, best_F)
            except RuntimeError:
                pass
    return SOFResult(best_F, best_g, cert, g_dyn, resid, it)


def integral_tracking_plant(A, B, C, W_int: float = 1.0, W_u: float = 1e-5) -> GeneralizedPlant:
    """The framework (2.25) augmented with integral action (our design, not in the dissertation).

    States (x, q) with q' = e_m = r - C x - n (integral of the measured tracking error, D = 0);
    w = [r, d, n] as in (2.26); performance z = [W_int q; W_u u]; the static gain acts on the
    measurements [e_m; q], so u = F_p e_m + F_i q is a PI law. Unlike z = r - y of (2.26), whose
    feedthrough D11 = I makes gamma >= 1 for every gain (and lets a negligible gain be optimal),
    this objective can only be made small by a loop that drives the integrated error down.
    """
    A, B, C = (np.asarray(M, dtype=float) for M in (A, B, C))
    n, m = B.shape
    p = C.shape[0]
    Z = np.zeros
    Aa = np.block([[A, Z((n, p))], [-C, Z((p, p))]])
    B1 = np.block([[Z((n, p)), B, Z((n, p))], [np.eye(p), Z((p, m)), -np.eye(p)]])
    B2 = np.vstack([B, Z((p, m))])
    C1 = np.block([[Z((p, n)), W_int * np.eye(p)], [Z((m, n)), Z((m, p))]])
    D12 = np.vstack([Z((p, m)), W_u * np.eye(m)])
    C2 = np.block([[-C, Z((p, p))], [Z((p, n)), np.eye(p)]])
    D21 = np.block([[np.eye(p), Z((p, m)), -np.eye(p)], [Z((p, 2 * p + m))]])
    return GeneralizedPlant(Aa, B1, B2, C1, C2, Z((p + m, 2 * p + m)), D12, D21, Z((2 * p, m)))
