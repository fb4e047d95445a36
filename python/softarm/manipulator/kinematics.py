"""Kinematics and workspace of the 2-DOF hydrogel manipulator, Section 2.2.4, eqs. (2.16)-(2.18).

The two Soft Voxel Actuators (SVAs) are modelled as parallel prismatic joints of heights p1, p2
(3 mm relaxed, 2 mm fully activated), spaced l = 6.5 mm apart, carrying a rigid T-shaped extension
of length d (25 mm or 9 mm). All lengths here are in metres (SI); the dissertation's mm appear only
in :mod:`softarm.manipulator.model` and in reports.
"""

from __future__ import annotations

import numpy as np

from softarm.published import section

_GEOM = section("manipulator_2dof_ch2_2")["geometry_mm"]
_SVA = section("manipulator_2dof_ch2_2")["sva"]

#: SVA spacing l in metres (Section 2.2.4).
SPACING_M: float = _GEOM["l_spacing"] * 1e-3
#: The two fabricated extension lengths d in metres.
EXTENSIONS_M: tuple[float, ...] = tuple(v * 1e-3 for v in _GEOM["d_extensions"])
#: SVA height range (activated, relaxed) in metres.
HEIGHT_RANGE_M: tuple[float, float] = (_SVA["height_range_mm"][0] * 1e-3,
                                       _SVA["height_range_mm"][1] * 1e-3)


def _check_d(d: float) -> float:
    d = float(d)
    if not np.isfinite(d) or d <= 0:
        raise ValueError(f"extension length d must be a positive number of metres, got {d}")
    return d


def forward_kinematics(p1, p2, d: float, l: float = SPACING_M) -> tuple[np.ndarray, np.ndarray]:
    """Tip position (x_e, y_e) from the SVA heights, eqs. (2.16)-(2.17).

    Parameters
    ----------
    p1, p2 : float or array, shape (...), SVA heights in m.
    d : extension length in m.
    l : SVA spacing in m.

    Returns
    -------
    x_e, y_e : arrays of the broadcast shape of p1, p2, in m.
    """
    d = _check_d(d)
    if l <= 0:
        raise ValueError(f"SVA spacing l must be positive (m), got {l}")
    p1 = np.asarray(p1, dtype=float)
    p2 = np.asarray(p2, dtype=float)
    phi = np.arctan((p1 - p2) / l)                      # (2.16)
    x_e = d * np.sin(phi)                               # (2.17)
    y_e = d * np.cos(phi) + 0.5 * (p1 + p2)             # (2.17)
    return x_e, y_e


def polar(x_e, y_e) -> tuple[np.ndarray, np.ndarray]:
    """Polar tip coordinates (theta, rho) of eq. (2.18).

    theta = arctan(x_e / y_e) in rad (measured from the vertical y axis), rho in the unit of the
    inputs. Arrays of any matching shape.
    """
    x_e = np.asarray(x_e, dtype=float)
    y_e = np.asarray(y_e, dtype=float)
    rho = np.hypot(x_e, y_e)                            # (2.18)
    theta = np.arctan2(x_e, y_e)                        # (2.18), quadrant-safe form
    return theta, rho


def cartesian(theta, rho) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`polar`: x = rho sin(theta), y = rho cos(theta)."""
    theta = np.asarray(theta, dtype=float)
    rho = np.asarray(rho, dtype=float)
    return rho * np.sin(theta), rho * np.cos(theta)


def inverse_kinematics(x_e, y_e, d: float, l: float = SPACING_M) -> tuple[np.ndarray, np.ndarray]:
    """SVA heights (p1, p2) in m that put the tip at (x_e, y_e) in m; inverts (2.16)-(2.17).

    Raises ValueError if |x_e| > d (no real extension angle).
    """
    d = _check_d(d)
    x_e = np.asarray(x_e, dtype=float)
    y_e = np.asarray(y_e, dtype=float)
    if np.any(np.abs(x_e) > d):
        raise ValueError(f"|x_e| must not exceed the extension length d = {d} m")
    phi = np.arcsin(x_e / d)
    mean = y_e - d * np.cos(phi)
    diff = l * np.tan(phi)
    return mean + 0.5 * diff, mean - 0.5 * diff


def workspace(d: float, n: int = 41, heights: tuple[float, float] = HEIGHT_RANGE_M,
              l: float = SPACING_M) -> tuple[np.ndarray, np.ndarray]:
    """Reachable tip positions on an n x n grid of SVA heights (Fig. 2.7b, c).

    Returns x, y arrays of shape (n, n) in m; row i is p1 = heights[0] + i * step, column j p2.
    """
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n}")
    lo, hi = heights
    if not 0 < lo < hi:
        raise ValueError(f"heights must satisfy 0 < min < max (m), got {heights}")
    p = np.linspace(lo, hi, n)
    p1, p2 = np.meshgrid(p, p, indexing="ij")
    return forward_kinematics(p1, p2, d, l)


def workspace_boundary(d: float, n: int = 50, heights: tuple[float, float] = HEIGHT_RANGE_M,
                       l: float = SPACING_M) -> np.ndarray:
    """Closed boundary of the workspace, shape (4 n + 1, 2) in m (image of the height square)."""
    lo, hi = heights
    s = np.linspace(lo, hi, n, endpoint=False)
    back = np.linspace(hi, lo, n, endpoint=False)
    edges = [(s, np.full(n, lo)), (np.full(n, hi), s), (back, np.full(n, hi)),
             (np.full(n, lo), back)]
    p1 = np.concatenate([e[0] for e in edges] + [[lo]])
    p2 = np.concatenate([e[1] for e in edges] + [[lo]])
    x, y = forward_kinematics(p1, p2, d, l)
    return np.column_stack([x, y])


def in_workspace(x_e, y_e, d: float, heights: tuple[float, float] = HEIGHT_RANGE_M,
                 l: float = SPACING_M) -> np.ndarray:
    """True where the tip point (m) is reachable with SVA heights inside ``heights``."""
    x_e = np.asarray(x_e, dtype=float)
    ok = np.abs(x_e) <= d
    p1, p2 = inverse_kinematics(np.where(ok, x_e, 0.0), y_e, d, l)
    lo, hi = heights
    tol = 1e-12
    return ok & (p1 >= lo - tol) & (p1 <= hi + tol) & (p2 >= lo - tol) & (p2 <= hi + tol)
