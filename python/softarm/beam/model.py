"""Semi-discrete Euler-Bernoulli beam, eqs. (2.1)-(2.7) of the dissertation, and exact modes.

The beam ``b^2 w'''' + w_tt = 0`` (2.1), ``b^2 = E I / (rho A_c)``, is discretized with the
second-order central difference (2.3) on nodes ``x_j = j h``, ``h = L / N``, ``j = 1..N``.
Ghost nodes close the stencil. Three boundary-condition variants are offered (Errata E1):

``"printed"``
    The dissertation's A_h exactly as printed after (2.5): ghost conditions (2.4),
    ``w_-1 = -w_1``, ``w_N+1 = w_N``, ``w_N+2 = w_N-1``. These are a *pinned* root (w = 0,
    w'' = 0) and a *guided* end (w' = 0, w''' = 0) at ``x = L + h/2`` -- not a cantilever.
``"clamped_free"``
    A true cantilever (2.2): clamped root (``w_-1 = w_1``) and a free tip at ``x_N`` with
    ``w''(L) = 0`` and ``w'''(L) = 0`` as central differences (``w_N+1 = 2 w_N - w_N-1``,
    ``w_N+2 = w_N-2 - 4 w_N-1 + 4 w_N``).
``"pinned_guided"``
    Pinned root and the guided end placed exactly at ``x_N = L`` (``w_N+1 = w_N-1``,
    ``w_N+2 = w_N-2``), the boundary problem whose mode is the dissertation's (2.15).

Units: SI throughout (m, kg, s, Pa). State ordering ``x = [w_1..w_N, dw_1..dw_N]`` as in (2.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from softarm.published import section

BOUNDARY_CONDITIONS = ("printed", "clamped_free", "pinned_guided")


@dataclass(frozen=True)
class BeamParams:
    """Material and geometry of the beam (Table 2.1 units: SI).

    Attributes: ``E_Pa`` Young's modulus, ``rho_kg_m3`` density, ``L_m`` length,
    ``A_c_m2`` cross-section area, ``I_m4`` area moment of inertia.
    """

    E_Pa: float
    rho_kg_m3: float
    L_m: float
    A_c_m2: float
    I_m4: float

    def __post_init__(self) -> None:
        for name in ("E_Pa", "rho_kg_m3", "L_m", "A_c_m2", "I_m4"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"BeamParams.{name} must be a positive finite number, got {v!r}")

    @property
    def b2(self) -> float:
        """``b^2 = E I / (rho A_c)`` of (2.1), in m^4/s^2."""
        return self.E_Pa * self.I_m4 / (self.rho_kg_m3 * self.A_c_m2)

    @property
    def b(self) -> float:
        """``b`` of (2.1), in m^2/s."""
        return float(np.sqrt(self.b2))

    @classmethod
    def table_2_1(cls) -> BeamParams:
        """The hydrogel beam of Table 2.1, read from the reference transcription."""
        t = section("beam_hinf_ch2_1")["table_2_1"]
        return cls(E_Pa=t["E_Pa"], rho_kg_m3=t["rho_kg_m3"], L_m=t["L_m"],
                   A_c_m2=t["A_c_m2"], I_m4=t["I_m4"])


def _check_N(N: int, minimum: int = 4) -> int:
    if int(N) != N or N < minimum:
        raise ValueError(f"N (number of segments) must be an integer >= {minimum}, got {N!r}")
    return int(N)


def _check_bc(bc: str) -> str:
    if bc not in BOUNDARY_CONDITIONS:
        raise ValueError(f"bc must be one of {BOUNDARY_CONDITIONS}, got {bc!r}")
    return bc


def stiffness_stencil(N: int, bc: str = "printed") -> np.ndarray:
    """The dimensionless matrix ``A_h`` (N x N) of (2.5) for boundary variant ``bc``.

    Row j is the five-point stencil (2.3) ``w_j+2 - 4 w_j+1 + 6 w_j - 4 w_j-1 + w_j-2`` with
    the ghost values eliminated. ``"printed"`` reproduces the printed matrix entry by entry.
    """
    N = _check_N(N)
    bc = _check_bc(bc)
    # Ghost values as linear combinations of interior nodes: index -1, 0 (root), N+1, N+2.
    # Each ghost is a dict {interior index (1-based): coefficient}.
    root = {0: {}}  # w(x_0) = 0 in every variant (2.4)
    if bc == "clamped_free":
        root[-1] = {1: 1.0}  # clamped: w' = 0 -> w_-1 = w_1
    else:
        root[-1] = {1: -1.0}  # pinned: w'' = 0 -> w_-1 = -w_1, (2.4)
    if bc == "printed":
        tip = {N + 1: {N: 1.0}, N + 2: {N - 1: 1.0}}  # (2.4) as printed
    elif bc == "pinned_guided":
        tip = {N + 1: {N - 1: 1.0}, N + 2: {N - 2: 1.0}}  # symmetric about x_N
    else:
        tip = {N + 1: {N: 2.0, N - 1: -1.0},  # w''(x_N) = 0
               N + 2: {N - 2: 1.0, N - 1: -4.0, N: 4.0}}  # w'''(x_N) = 0
    ghosts = {**root, **tip}
    stencil = (1.0, -4.0, 6.0, -4.0, 1.0)
    Ah = np.zeros((N, N))
    for j in range(1, N + 1):  # (2.3)
        for off, c in zip(range(-2, 3), stencil):
            idx = j + off
            if 1 <= idx <= N:
                Ah[j - 1, idx - 1] += c
            else:
                for k, ck in ghosts[idx].items():
                    Ah[j - 1, k - 1] += c * ck
    return Ah


def state_space(params: BeamParams, N: int, bc: str = "printed"):
    """Beam state-space model (2.5)-(2.7).

    Returns ``(A, B, C, D)`` with shapes (2N, 2N), (2N, N), (2N, 2N), (2N, N). State in m and
    m/s, input u in m/s^2 per node (a distributed moment expressed as a nodal acceleration, as
    B = [0; I] in (2.7) implies).
    """
    N = _check_N(N)
    h = params.L_m / N
    Ah = stiffness_stencil(N, bc)
    Z, eye = np.zeros((N, N)), np.eye(N)
    A = np.block([[Z, eye], [-(params.b2 / h**4) * Ah, Z]])  # (2.5)
    B = np.vstack([Z, eye])  # (2.7)
    C = np.eye(2 * N)
    D = np.vstack([Z, eye])
    return A, B, C, D


def model_frequencies(params: BeamParams, N: int, bc: str = "printed") -> np.ndarray:
    """Natural frequencies of the semi-discrete model, rad/s, ascending, shape (N,)."""
    N = _check_N(N)
    h = params.L_m / N
    lam = np.linalg.eigvals((params.b2 / h**4) * stiffness_stencil(N, bc))
    if np.max(np.abs(lam.imag)) > 1e-8 * np.max(np.abs(lam)) or np.min(lam.real) <= 0:
        raise ValueError(f"stiffness matrix of variant {bc!r} is not positive (eigenvalues {lam})")
    return np.sort(np.sqrt(lam.real))


def _cantilever_beta_L(n_modes: int) -> np.ndarray:
    """Roots of ``cos(z) cosh(z) = -1`` (clamped-free), ascending, shape (n_modes,)."""
    f = lambda z: np.cos(z) * np.cosh(z) + 1.0
    roots = []
    for n in range(1, n_modes + 1):
        lo, hi = (n - 0.5) * np.pi - 0.5 * np.pi, (n - 0.5) * np.pi + 0.5 * np.pi
        lo = max(lo, 1e-3)
        roots.append(brentq(f, lo, hi, xtol=1e-14))
    return np.array(roots)


def exact_frequencies(params: BeamParams, kind: str, n_modes: int = 3,
                      length_m: float | None = None) -> np.ndarray:
    """Exact natural frequencies of the continuum beam (2.1), rad/s, shape (n_modes,).

    ``kind`` is ``"pinned_guided"`` (``omega_n = b ((2n-1) pi / (2 L))^2``) or
    ``"clamped_free"`` (``omega_n = b (beta_n L)^2 / L^2``, ``cos(beta L) cosh(beta L) = -1``).
    ``length_m`` overrides L (the printed A_h places its guided end at L + h/2).
    """
    if n_modes < 1:
        raise ValueError(f"n_modes must be >= 1, got {n_modes}")
    L = params.L_m if length_m is None else float(length_m)
    n = np.arange(1, n_modes + 1)
    if kind == "pinned_guided":
        return params.b * ((2 * n - 1) * np.pi / (2 * L)) ** 2
    if kind == "clamped_free":
        return params.b * _cantilever_beta_L(n_modes) ** 2 / L**2
    raise ValueError(f"kind must be 'pinned_guided' or 'clamped_free', got {kind!r}")


def exact_counterpart(params: BeamParams, N: int, bc: str) -> tuple[str, float]:
    """Continuum problem that variant ``bc`` approximates: ``(kind, length_m)``."""
    _check_bc(bc)
    if bc == "printed":
        return "pinned_guided", params.L_m + 0.5 * params.L_m / N
    return bc, params.L_m


def cantilever_mode_shape(beta_L: float, xi: np.ndarray) -> np.ndarray:
    """Clamped-free mode shape at ``xi = x / L`` (dimensionless, shape like xi), unit scale.

    ``phi = cos z - cosh z - sigma (sin z - sinh z)``, ``z = beta_L xi``,
    ``sigma = (cosh + cos) / (sinh + sin)`` at beta_L; evaluated with decaying exponentials so
    that high modes (beta_L ~ 100) do not lose all digits to cancellation.
    """
    bl = float(beta_L)
    z = bl * np.asarray(xi, dtype=float)
    eb = np.exp(-bl)
    # denominators scaled by e^-bl: (sinh + sin) e^-bl = (1 - e^-2bl)/2 + sin(bl) e^-bl
    den = 0.5 * (1.0 - eb * eb) + np.sin(bl) * eb
    sigma = (0.5 * (1.0 + eb * eb) + np.cos(bl) * eb) / den
    one_minus_sigma = (np.sin(bl) * eb - np.cos(bl) * eb - eb * eb) / den
    # cosh z - sigma sinh z = ((1 - sigma) e^z + (1 + sigma) e^-z) / 2
    hyper = 0.5 * (one_minus_sigma * np.exp(z) + (1.0 + sigma) * np.exp(-z))
    return np.cos(z) - sigma * np.sin(z) - hyper


def initial_condition_2_14(params: BeamParams, N: int) -> np.ndarray:
    """State at t = 0 from (2.14): ``w(x_j, 0) = sin(3 pi x_j / (2L))``, zero velocity; (2N,)."""
    N = _check_N(N)
    x = params.L_m * np.arange(1, N + 1) / N
    return np.concatenate([np.sin(1.5 * np.pi * x / params.L_m), np.zeros(N)])


def exact_free_vibration(params: BeamParams, kind: str, x: np.ndarray, t: np.ndarray,
                         n_modes: int = 40) -> np.ndarray:
    """Exact continuum response to (2.14), m, shape (len(t), len(x)).

    ``"pinned_guided"``: (2.15), ``sin(3 pi x / 2L) cos(9 pi^2 b t / (4 L^2))`` (the initial
    shape is a mode). ``"clamped_free"``: the modal series ``sum c_n phi_n(x) cos(omega_n t)``
    with ``c_n`` the projections of (2.14) on the orthogonal cantilever modes.
    """
    x = np.asarray(x, dtype=float)
    t = np.asarray(t, dtype=float)
    L = params.L_m
    if kind == "pinned_guided":
        w = 9.0 * np.pi**2 * params.b / (4.0 * L**2)  # (2.15)
        return np.outer(np.cos(w * t), np.sin(1.5 * np.pi * x / L))
    if kind != "clamped_free":
        raise ValueError(f"kind must be 'pinned_guided' or 'clamped_free', got {kind!r}")
    betas = _cantilever_beta_L(n_modes)
    xi = np.linspace(0.0, 1.0, 4001)
    f0 = np.sin(1.5 * np.pi * xi)
    out = np.zeros((t.size, x.size))
    for bl in betas:
        phi = cantilever_mode_shape(bl, xi)
        c = np.trapezoid(f0 * phi, xi) / np.trapezoid(phi * phi, xi)
        omega = params.b * bl**2 / L**2
        out += c * np.outer(np.cos(omega * t), cantilever_mode_shape(bl, x / L))
    return out
