"""Rod description: the immutable model of a Cosserat rod (Section 3.1.1).

A :class:`Rod` holds geometry, material and discretization; :meth:`Rod.model` validates it and
builds the C++ ``RodModel``. Node arrays have N + 1 rows (node j at s = j L / N), SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from softarm._native import core


def _node_array(name: str, value, n_nodes: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n_nodes, float(a))
    if a.shape != (n_nodes,):
        raise ValueError(f"{name} must be a scalar or an array of N+1 = {n_nodes} values, "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} must be positive and finite [m]")
    return a


def _rows3(name: str, value, n_nodes: int) -> np.ndarray | None:
    if value is None:
        return None
    a = np.asarray(value, dtype=float)
    if a.shape == (3,):
        a = np.tile(a, (n_nodes, 1))
    if a.shape != (n_nodes, 3):
        raise ValueError(f"{name} must have shape (3,) or (N+1, 3) = ({n_nodes}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return np.ascontiguousarray(a)


@dataclass(frozen=True)
class Rod:
    """A Cosserat rod.

    Parameters
    ----------
    length : float
        Undeformed length L [m].
    N : int
        Number of intervals (ds = L / N, as in Table 3.1); the rod has N + 1 nodes.
    E : float
        Young's modulus [Pa].
    density : float
        Density rho [kg/m^3].
    radius : float or array (N+1,)
        Circular section radius [m]; an array gives any profile (see :meth:`tapered`).
    width, height : float or array (N+1,)
        Rectangular section sides along local x and y [m] (instead of ``radius``).
    G : float, optional
        Shear modulus [Pa]. Default from ``poisson``.
    poisson : float
        Poisson ratio used when G is not given (default 0.5: incompressible, the Cosserat
        assumption of Section 3.1.1), G = E / (2 (1 + poisson)).
    shear_coefficient : float, optional
        Timoshenko shear coefficient kappa in K_se = diag(kappa G A, kappa G A, E A) (alpha_c
        of (3.9)). Default from the section and the Poisson ratio nu = E / (2 G) - 1 (clamped
        to [-0.99, 0.5]): circular 6 (1 + nu)^2 / (7 + 12 nu + 4 nu^2) (Timoshenko 1922; 27/28
        at nu = 0.5, the value Kaneko 1975 found best and PyElastica uses), rectangular
        10 (1 + nu) / (12 + 11 nu) (Cowper 1966). The dissertation's 4/3 and 3/2 are the ratios
        of peak to mean shear stress, not shear stiffness factors (docs/cosserat.md, "Shear").
    tau : float
        Damping time [s]: B_se = tau K_se, B_bt = tau K_bt (3.9).
    damping_se, damping_bt : array (N+1, 3), optional
        Explicit diagonals of B_se [N s] and B_bt [N m^2 s] per node, replacing tau K.
    v_star, u_star : array (3,) or (N+1, 3), optional
        Undeformed strains (default v* = (0, 0, 1), u* = 0); a nonzero u* gives a pre-curved rod.
    base_position : array (3,)
        p(0) [m] (3.5).
    base_rotation : array (3, 3)
        R(0) (3.5); the rod's local z axis is R(0) e3 at the base.
    """

    length: float
    N: int
    E: float
    density: float
    radius: float | np.ndarray | None = None
    width: float | np.ndarray | None = None
    height: float | np.ndarray | None = None
    G: float | None = None
    poisson: float = 0.5
    shear_coefficient: float | None = None
    tau: float = 0.0
    damping_se: np.ndarray | None = None
    damping_bt: np.ndarray | None = None
    v_star: np.ndarray | None = None
    u_star: np.ndarray | None = None
    base_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self):
        _check_N(self.N)  # at construction: N = 0 must not survive until a model is built

    @classmethod
    def tapered(cls, length: float, N: int, r_proximal: float, r_distal: float, **kw) -> Rod:
        """Circular rod whose radius falls linearly from ``r_proximal`` (base) to ``r_distal`` [m]."""
        for name, r in (("r_proximal", r_proximal), ("r_distal", r_distal)):
            if not (np.isfinite(r) and r > 0):
                raise ValueError(f"{name} must be positive [m], got {r}")
        _check_N(N)
        return cls(length=length, N=N, radius=np.linspace(r_proximal, r_distal, N + 1), **kw)

    def with_(self, **changes) -> Rod:
        """A copy with some fields changed (e.g. ``rod.with_(N=80)``)."""
        return replace(self, **changes)

    @property
    def n_nodes(self) -> int:
        return self.N + 1

    @property
    def s(self) -> np.ndarray:
        """Arc length of the nodes [m], shape (N+1,)."""
        return np.linspace(0.0, self.length, self.N + 1)

    @property
    def shear_modulus(self) -> float:
        """G [Pa], given or from E and the Poisson ratio."""
        if self.G is not None:
            return float(self.G)
        if not (-1.0 < self.poisson <= 0.5):
            raise ValueError(f"poisson must be in (-1, 0.5], got {self.poisson}")
        return float(self.E) / (2.0 * (1.0 + self.poisson))

    def section_dims(self) -> tuple[str, np.ndarray, np.ndarray]:
        """(shape, dim_a, dim_b) per node: radius for circles, width and height for rectangles."""
        _check_N(self.N)
        nn = self.N + 1
        if self.radius is not None:
            if self.width is not None or self.height is not None:
                raise ValueError("give either radius (circular) or width and height (rectangular)")
            return "circular", _node_array("radius", self.radius, nn), np.zeros(0)
        if self.width is None or self.height is None:
            raise ValueError("the section needs radius, or both width and height [m]")
        return ("rectangular", _node_array("width", self.width, nn),
                _node_array("height", self.height, nn))

    def area(self) -> np.ndarray:
        """Undeformed cross-section area per node [m^2], shape (N+1,)."""
        shape, a, b = self.section_dims()
        return np.pi * a**2 if shape == "circular" else a * b

    def model(self):
        """Validate and build the C++ model (``softarm._core.RodModel``)."""
        _check_N(self.N)
        for name in ("length", "E", "density"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"{name} must be positive and finite, got {val}")
        if not (np.isfinite(self.tau) and self.tau >= 0):
            raise ValueError(f"tau must be >= 0 [s], got {self.tau}")
        shape, a, b = self.section_dims()
        nn = self.N + 1
        rot = np.asarray(self.base_rotation, dtype=float)
        pos = np.asarray(self.base_position, dtype=float)
        if rot.shape != (3, 3) or pos.shape != (3,):
            raise ValueError("base_position must have shape (3,) and base_rotation (3, 3)")
        G = self.shear_modulus
        if not (np.isfinite(G) and G > 0):
            raise ValueError(f"G must be positive [Pa], got {G}")
        kappa = self.shear_coefficient
        if kappa is not None and not (np.isfinite(kappa) and kappa > 0):
            raise ValueError(f"shear_coefficient must be positive (or None for the default from "
                             f"the section and Poisson ratio), got {kappa}")
        return core.make_model(
            float(self.length), int(self.N), shape, a, b, float(self.E), G, float(self.density),
            float(self.tau), _rows3("damping_se", self.damping_se, nn),
            _rows3("damping_bt", self.damping_bt, nn), _rows3("v_star", self.v_star, nn),
            _rows3("u_star", self.u_star, nn), pos, rot, float(kappa or 0.0))


# Fewest RK4 intervals accepted. Below 4 even the validated elastica at alpha = 10 (tip turned
# by 82 degrees) misses its tip by more than 0.3 % of L (measured: 1.2 % at N = 2, 0.35 % at 3,
# 0.16 % at 4; docs/cosserat.md, "Resolution"). Larger loads need more: statics.py checks the
# resolution of the solved shape against its tension or compression.
MIN_INTERVALS = 4


def _check_N(N) -> None:
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < MIN_INTERVALS:
        raise ValueError(f"N (number of intervals, ds = L/N) must be an integer >= "
                         f"{MIN_INTERVALS}, got {N!r}")
