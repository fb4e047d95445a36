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
    """Generalized plant (2.25) for output feedback u = F y.

    ``x' = A x + B1 w + B2 u`` (continuous, ``dt=None``) or ``x[k+1] = ...`` (discrete,
    sample time ``dt`` in s); ``z = C1 x + D11 w + D12 u``; ``y = C2 x + D21 w + D22 u``.

    Shapes: A (n, n), B1 (n, nw), B2 (n, nu), C1 (nz, n), C2 (ny, n), D11 (nz, nw),
    D12 (nz, nu), D21 (ny, nw), D22 (ny, nu); D22 may be non-zero.
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray
    dt: float | None = None

    def __post_init__(self) -> None:
        for name in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22"):
            M = np.atleast_2d(np.asarray(getattr(self, name), dtype=float))
            if not np.all(np.isfinite(M)):
                raise ValueError(f"GeneralizedPlant.{name} contains NaN or inf")
            object.__setattr__(self, name, M)
        n = self.A.shape[0]
        nw, nu = self.B1.shape[1], self.B2.shape[1]
        nz, ny = self.C1.shape[0], self.C2.shape[0]
        want = {"A": (n, n), "B1": (n, nw), "B2": (n, nu), "C1": (nz, n), "C2": (ny, n),
                "D11": (nz, nw), "D12": (nz, nu), "D21": (ny, nw), "D22": (ny, nu)}
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"GeneralizedPlant.{name} has shape "
                                 f"{getattr(self, name).shape}, expected {shape}")
        if self.dt is not None and not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"GeneralizedPlant.dt must be None (continuous) or > 0 s, got "
                             f"{self.dt}")

    @property
    def discrete(self) -> bool:
        """True for a discrete-time plant (``dt`` set)."""
        return self.dt is not None

    @classmethod
    def from_statespace(cls, sys, n_controls: int, n_measurements: int) -> GeneralizedPlant:
        """Partition a python-control ``StateSpace`` with inputs [w; u] and outputs [z; y].

        The last ``n_controls`` inputs are u, the last ``n_measurements`` outputs are y.
        A discrete system (``sys.dt`` > 0) gives a discrete plant; ``dt = True`` (unspecified
        sampling time) is rejected.
        """
        A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
        m, p = B.shape[1], C.shape[0]
        if not (0 < n_controls < m and 0 < n_measurements < p):
            raise ValueError(f"need 0 < n_controls < {m} inputs and 0 < n_measurements < {p} "
                             f"outputs; got {n_controls}, {n_measurements}")
        dt = sys.dt
        if dt is True:
            raise ValueError("StateSpace.dt is True (unspecified); give the sample time in s")
        dt = None if not dt else float(dt)
        iw, iz = m - n_controls, p - n_measurements
        return cls(A, B[:, :iw], B[:, iw:], C[:iz], C[iz:], D[:iz, :iw], D[:iz, iw:],
                   D[iz:, :iw], D[iz:, iw:], dt)

    def transformed(self, T: np.ndarray) -> GeneralizedPlant:
        """The same plant in state coordinates x = T xi (static output gains are unchanged)."""
        Ti = np.linalg.inv(T)
        return GeneralizedPlant(Ti @ self.A @ T, Ti @ self.B1, Ti @ self.B2, self.C1 @ T,
                                self.C2 @ T, self.D11, self.D12, self.D21, self.D22, self.dt)

    def with_(self, **kw) -> GeneralizedPlant:
        """Copy with some matrices replaced."""
        d = {k: getattr(self, k) for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21",
                                           "D22", "dt")}
        d.update(kw)
        return GeneralizedPlant(**d)


def bilinear_equivalent(plant: GeneralizedPlant) -> GeneralizedPlant:
    """Continuous plant with the same frequency responses on a warped axis (z = (1+s)/(1-s)).

    A static gain commutes with the substitution, so the closed loops of both plants under the
    same F have equal H-inf norms and the same stability. Raises ValueError when A has an
    eigenvalue at -1.
    """
    if not plant.discrete:
        return plant
    n = plant.A.shape[0]
    M = plant.A + np.eye(n)
    if np.linalg.cond(M) > 1e12:
        raise ValueError("the discrete plant has a pole at z = -1; no bilinear equivalent")
    Mi = np.linalg.inv(M)
    r2 = np.sqrt(2.0)
    B = np.hstack([plant.B1, plant.B2])
    C = np.vstack([plant.C1, plant.C2])
    Ac = Mi @ (plant.A - np.eye(n))
    Bc = r2 * Mi @ B
    Cc = r2 * C @ Mi
    Dc = np.block([[plant.D11, plant.D12], [plant.D21, plant.D22]]) - C @ Mi @ B
    nw, nz = plant.B1.shape[1], plant.C1.shape[0]
    return GeneralizedPlant(Ac, Bc[:, :nw], Bc[:, nw:], Cc[:nz], Cc[nz:], Dc[:nz, :nw],
                            Dc[:nz, nw:], Dc[nz:, :nw], Dc[nz:, nw:], None)


def fixed_order_augmentation(plant: GeneralizedPlant, order: int) -> GeneralizedPlant:
    """Plant whose static gains are the dynamic controllers of ``order`` k.

    States [x; xk], controls [u; uk], measurements [xk; y]: the static gain
    ``F = [[Ak, Bk], [Ck, Dk]]`` (shape (k + nu, k + ny)) of the augmented plant is the
    controller ``xk' = Ak xk + Bk y, u = Ck xk + Dk y``. Split a result with
    :func:`split_dynamic_gain`.
    """
    k = int(order)
    if k < 0:
        raise ValueError(f"order must be >= 0, got {order}")
    if k == 0:
        return plant
    n, nu, ny = plant.A.shape[0], plant.B2.shape[1], plant.C2.shape[0]
    nw, nz = plant.B1.shape[1], plant.C1.shape[0]
    Z = np.zeros
    return GeneralizedPlant(
        np.block([[plant.A, Z((n, k))], [Z((k, n + k))]]),
        np.vstack([plant.B1, Z((k, nw))]),
        np.block([[Z((n, k)), plant.B2], [np.eye(k), Z((k, nu))]]),
        np.hstack([plant.C1, Z((nz, k))]),
        np.block([[Z((k, n)), np.eye(k)], [plant.C2, Z((ny, k))]]),
        plant.D11, np.hstack([Z((nz, k)), plant.D12]),
        np.vstack([Z((k, nw)), plant.D21]),
        np.block([[Z((k, k)), Z((k, nu))], [Z((ny, k)), plant.D22]]), plant.dt)


def split_dynamic_gain(F: np.ndarray, order: int):
    """(Ak, Bk, Ck, Dk) of a gain from :func:`fixed_order_augmentation`."""
    k = int(order)
    return F[:k, :k], F[:k, k:], F[k:, :k], F[k:, k:]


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
    W = np.eye(nu) - F @ plant.D22
    if np.linalg.cond(W) > 1e12:
        raise ValueError("the loop u = F y is not well posed: I - F D22 is singular")
    M = np.linalg.inv(W)
    FM = M @ F                                       # u = FM (C2 x + D21 w)
    Acl = plant.A + plant.B2 @ FM @ plant.C2
    Bcl = plant.B1 + plant.B2 @ FM @ plant.D21
    Ccl = plant.C1 + plant.D12 @ FM @ plant.C2
    Dcl = plant.D11 + plant.D12 @ FM @ plant.D21
    return Acl, Bcl, Ccl, Dcl


def is_stable(plant: GeneralizedPlant, Acl: np.ndarray, decay_rate: float = 0.0) -> bool:
    """Poles of Acl left of -decay_rate (continuous) or inside the unit disc (discrete)."""
    ev = np.linalg.eigvals(Acl)
    if plant.discrete:
        return bool(np.all(np.abs(ev) < 1.0))
    return bool(np.all(ev.real < -decay_rate))


def certified_norm(plant: GeneralizedPlant, F: np.ndarray) -> float:
    """Closed-loop H-inf norm by python-control/slycot (independent of our LMIs, continuous or
    discrete); inf if the closed loop is unstable."""
    import control

    Acl, Bcl, Ccl, Dcl = closed_loop(plant, F)
    if not is_stable(plant, Acl):
        return float("inf")
    sys = control.ss(Acl, Bcl, Ccl, Dcl, plant.dt if plant.discrete else 0)
    return float(control.linfnorm(sys, tol=1e-8)[0])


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


def _f_step(pl: GeneralizedPlant, P: np.ndarray, eps: float, mask=None, gain_bound=None):
    """min gamma over F with the Lyapunov matrix P fixed (bounded-real LMI, linear in F);
    entries outside ``mask`` are zero, ``|F_ij| <= gain_bound``."""
    nu, ny = pl.B2.shape[1], pl.C2.shape[0]
    nw, nz = pl.B1.shape[1], pl.C1.shape[0]
    if np.any(pl.D22):
        raise ValueError("F-step needs D22 = 0 (a strictly proper measured path)")
    F = cp.Variable((nu, ny))
    g = cp.Variable()
    extra = []
    if mask is not None and not np.all(mask):
        extra.append(cp.multiply(~mask, F) == 0)
    if gain_bound is not None:
        extra.append(cp.abs(F) <= gain_bound)
    Acl = pl.A + pl.B2 @ F @ pl.C2
    Bcl = pl.B1 + pl.B2 @ F @ pl.D21
    Ccl = pl.C1 + pl.D12 @ F @ pl.C2
    Dcl = pl.D11 + pl.D12 @ F @ pl.D21
    M = cp.bmat([[Acl.T @ P + P @ Acl, P @ Bcl, Ccl.T],
                 [Bcl.T @ P, -g * np.eye(nw), Dcl.T],
                 [Ccl, Dcl, -g * np.eye(nz)]])
    prob = cp.Problem(cp.Minimize(g), [_lmi_margin(0.5 * (M + M.T), eps)] + extra)
    _solve(prob)
    Fv = np.asarray(F.value)
    if mask is not None:
        Fv = np.where(mask, Fv, 0.0)
    if gain_bound is not None:
        Fv = np.clip(Fv, -gain_bound, gain_bound)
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


def _stabilize(pl: GeneralizedPlant, mask, gain_bound, margin: float = 1e-3,
               seed: int = 0, starts: int = 12) -> np.ndarray:
    """A static gain with spectral abscissa of A + B2 F C2 below -margin (times the scale of
    A): Nelder-Mead on the spectral abscissa over the free entries, from F = 0 and from
    random starts of growing size. Raises RuntimeError when none is found."""
    nu, ny = pl.B2.shape[1], pl.C2.shape[0]
    free = np.ones((nu, ny), bool) if mask is None else np.asarray(mask, bool)
    scale = max(1.0, float(np.linalg.norm(pl.A, 2)))
    target = -margin * scale

    def gain(f):
        F = np.zeros((nu, ny))
        F[free] = f
        return F

    def abscissa(f):
        if gain_bound is not None and np.max(np.abs(f)) > gain_bound:
            return np.inf
        return float(np.max(np.linalg.eigvals(pl.A + pl.B2 @ gain(f) @ pl.C2).real))

    rng = np.random.default_rng(seed)
    best = (np.inf, None)
    for k in range(starts):
        f0 = np.zeros(int(free.sum())) if k == 0 else \
            rng.standard_normal(int(free.sum())) * 10.0 ** (k % 4 - 1)
        if gain_bound is not None:
            f0 = np.clip(f0, -gain_bound, gain_bound)
        res = minimize(abscissa, f0, method="Nelder-Mead",
                       options={"maxiter": 300 * f0.size, "xatol": 1e-8, "fatol": 1e-10})
        if res.fun < best[0]:
            best = (res.fun, res.x)
        if best[0] < target:
            return gain(best[1])
    raise RuntimeError(f"the stabilization phase reached spectral abscissa {best[0]:.4g} "
                       f"(needs < {target:.3g}; the plant may not be stabilizable by a static "
                       f"gain with this mask)")


def _sof_continuous(plant: GeneralizedPlant, gamma_slack: float = 1.05,
                    ccl_iterations: int = 30, alternations: int = 30,
                    gamma_raises: int = 6, polish: bool = True,
                    eps: float = 1e-7, mask=None, gain_bound=None) -> SOFResult:
    """Steps 1-4 of :func:`hinf_static_output_feedback` for a continuous plant, D22 = 0."""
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
            F, g_lmi = _f_step(pl, P, eps, mask, gain_bound)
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
    if best_F is None or not np.isfinite(certified_norm(plant, best_F)):
        # stabilization phase: the coupling P1 P2 = I was not reached; find a stabilizing
        # gain directly, then descend by P-/F-step alternation from it
        try:
            best_F = _stabilize(pl, mask, gain_bound)
        except RuntimeError as exc:
            raise RuntimeError(f"no stabilizing static output feedback found: cone "
                               f"complementarity stalled at gamma {g_fix:.4g} (coupling "
                               f"residual ||P1 P2 - I|| = {resid:.2e}) and {exc}") from exc
        g_best = certified_norm(plant, best_F)
        for _ in range(alternations):
            try:
                P, _ = _p_step(pl, best_F, eps)
                F, _ = _f_step(pl, P, eps, mask, gain_bound)
            except RuntimeError:
                break
            g = certified_norm(plant, F)
            if not g < g_best * (1 - 1e-6):
                break
            best_F, g_best = F, g
    cert = certified_norm(plant, best_F)
    if not np.isfinite(cert):
        raise RuntimeError("the static gain from the LMIs does not stabilize the plant")
    if polish:
        # local descent on the true closed-loop norm over the free entries (the F-P
        # alternation tends to stall), inside the gain bound
        free = np.ones(best_F.shape, bool) if mask is None else np.asarray(mask, bool)

        def objective(f):
            F = np.zeros(best_F.shape)
            F[free] = f
            if gain_bound is not None and np.max(np.abs(f)) > gain_bound:
                return np.inf
            return certified_norm(plant, F)

        res = minimize(objective, best_F[free], method="Nelder-Mead",
                       options={"maxiter": 400 * int(free.sum()), "xatol": 1e-6,
                                "fatol": 1e-9})
        if res.fun < cert:
            best_F = np.zeros(best_F.shape)
            best_F[free] = res.x
            cert = certified_norm(plant, best_F)
    # the reported bound is the bounded-real LMI at the returned gain (tight: the P-step
    # optimum); if that SDP fails no bound is reported (nan), never a stale, loose one
    try:
        _, best_g = _p_step(pl, best_F, eps)
    except RuntimeError:
        best_g = float("nan")
    return SOFResult(best_F, best_g, cert, g_dyn, resid, it)


def hinf_static_output_feedback(plant: GeneralizedPlant, mask=None, gain_bound=None,
                                decay_rate: float = 0.0, gamma_slack: float = 1.05,
                                ccl_iterations: int = 30, alternations: int = 30,
                                gamma_raises: int = 6, polish: bool = True,
                                eps: float = 1e-7) -> SOFResult:
    """Static H-inf output feedback u = F y by the Duan-Yu conditions with P1 P2 = I.

    Parameters
    ----------
    plant : :class:`GeneralizedPlant`, continuous or discrete, D22 may be non-zero. For a
        dynamic controller of order k pass ``fixed_order_augmentation(plant, k)``.
    mask : (nu, ny) bool, optional; entries of F outside it are exactly zero (decentralized,
        banded, tridiagonal structures). With D22 != 0 only the full mask is accepted (the
        loop shift below does not preserve sparsity).
    gain_bound : optional bound ``|F_ij| <= gain_bound`` (units of u per unit of y), so that
        the gain is implementable (without it the optimum can sit at gains that put poles at
        -1e8 rad/s for a 0.2 % better gamma).
    decay_rate : alpha >= 0 in 1/s (continuous plants): the synthesis runs on A + alpha I, so
        every closed-loop pole lies left of -alpha.
    gamma_slack, ccl_iterations, alternations, gamma_raises, polish, eps : see below.

    Method
    ------
    A discrete plant is replaced by its bilinear equivalent (same norm and stability for every
    static F); D22 != 0 by the loop shift F~ = (I - F D22)^-1 F (design for D22 = 0, then
    F = F~ (I + D22 F~)^-1). No stabilizing start is needed: the cone-complementarity phase
    below is the stabilization phase.

    1. gamma_dyn = min gamma s.t. the theorem's LMIs (a lower bound, full-order dynamic).
    2. At gamma = gamma_slack * gamma_dyn, cone complementarity: minimize trace(P1_k P2 + P2_k P1)
       subject to the LMIs until ||P1 P2 - I|| is small (P1 = P2^-1); if it stalls, raise gamma
       by 25 % (at most ``gamma_raises`` times) and repeat.
    3. F-step with P = P1 fixed (bounded-real LMI linear in F, with mask and bound), then
       alternate P- and F-steps.
    4. ``polish``: Nelder-Mead on the certified norm over the free entries of F, then a final
       P-step so that ``gamma_lmi`` is the bounded-real LMI bound of the returned gain (nan if
       that SDP fails).

    Returns
    -------
    :class:`SOFResult`; ``gamma_certified`` is the python-control norm of the closed loop of
    the given plant (unshifted) and ``gamma_lmi`` the LMI level of the (shifted, transformed)
    design plant. Raises ValueError for an unstabilizable or undetectable plant or a bad mask,
    RuntimeError when no stabilizing static gain is found.
    """
    if decay_rate < 0 or not np.isfinite(decay_rate):
        raise ValueError(f"decay_rate must be finite and >= 0 (1/s), got {decay_rate}")
    if decay_rate and plant.discrete:
        raise ValueError("decay_rate applies to continuous plants; for a discrete plant "
                         "scale A by 1 / r to keep the poles inside radius r")
    nu, ny = plant.B2.shape[1], plant.C2.shape[0]
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (nu, ny):
            raise ValueError(f"mask must have shape ({nu}, {ny}) (nu, ny), got {mask.shape}")
        if not mask.any():
            raise ValueError("mask has no free entry")
        if np.any(plant.D22) and not mask.all():
            raise ValueError("a structured mask needs D22 = 0 (the D22 loop shift fills F)")
    if gain_bound is not None and not gain_bound > 0:
        raise ValueError(f"gain_bound must be > 0, got {gain_bound}")
    work = bilinear_equivalent(plant)
    if decay_rate:
        work = work.with_(A=work.A + decay_rate * np.eye(work.A.shape[0]))
    D22 = work.D22
    if np.any(D22):
        if gain_bound is not None:
            raise ValueError("gain_bound with D22 != 0 is not supported (the loop shift "
                             "changes the gain)")
        work = work.with_(D22=np.zeros_like(D22))
    res = _sof_continuous(work, gamma_slack, ccl_iterations, alternations, gamma_raises,
                          polish, eps, mask, gain_bound)
    F = res.F
    if np.any(D22):
        F = F @ np.linalg.inv(np.eye(ny) + D22 @ F)
    cert = certified_norm(plant, F)
    if not np.isfinite(cert):
        raise RuntimeError("the designed gain does not stabilize the plant")
    return SOFResult(F, res.gamma_lmi, cert, res.gamma_dynamic_lower_bound,
                     res.coupling_residual, res.iterations)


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
