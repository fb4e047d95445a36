"""Reference paths (2.27), disturbance (2.28) and noise (2.29) of Sections 2.2.9-2.2.10.

Paths are tip positions in mm (the dissertation's unit, used at this edge only); time in s.
"""

from __future__ import annotations

import re

import numpy as np

from softarm.published import section

_REF = section("manipulator_2dof_ch2_2")
_TRAJ = _REF["reference_trajectory_eq_2_27"]

#: Ellipse period of (2.27), s.
ELLIPSE_PERIOD_S: float = float(_TRAJ["period_s"])

SHAPES = ("ellipse", "half_ellipse", "quarter_ellipse")


def ellipse_parameters(d_mm: int) -> tuple[float, float, float]:
    """(alpha, beta, gamma) of (2.27) in mm for the 25 mm or 9 mm extension."""
    key = f"d{int(d_mm)}mm"
    if key not in _TRAJ:
        raise ValueError(f"d_mm must be 25 or 9, got {d_mm}")
    p = _TRAJ[key]
    return float(p["alpha"]), float(p["beta"]), float(p["gamma"])


def ellipse(t, d_mm: int = 25, period_s: float = ELLIPSE_PERIOD_S) -> np.ndarray:
    """Elliptic reference of (2.27): r = [alpha sin(2 pi t/T), beta + gamma cos(2 pi t/T)].

    t: shape (T,) in s. Returns tip positions (x, y), shape (T, 2), in mm.
    """
    a, b, g = ellipse_parameters(d_mm)
    w = 2.0 * np.pi / period_s
    t = np.asarray(t, dtype=float)
    return np.column_stack([a * np.sin(w * t), b + g * np.cos(w * t)])   # (2.27)


def _closed_polyline_at_constant_speed(vertices: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Point at fraction s in [0, 1) of the arc length along a closed polyline (N, 2)."""
    seg = np.diff(vertices, axis=0)
    length = np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])
    pos = np.mod(s, 1.0) * length[-1]
    x = np.interp(pos, length, vertices[:, 0])
    y = np.interp(pos, length, vertices[:, 1])
    return np.column_stack([x, y])


def _shape_vertices(shape: str, d_mm: int, n_arc: int = 400) -> np.ndarray:
    a, b, g = ellipse_parameters(d_mm)
    if shape == "half_ellipse":
        # upper half of the ellipse (x from -alpha to alpha over the top), closed by the chord
        s = np.linspace(-0.5 * np.pi, 0.5 * np.pi, n_arc)
        arc = np.column_stack([a * np.sin(s), b + g * np.cos(s)])
        return np.vstack([arc, arc[:1]])
    if shape == "quarter_ellipse":
        # quarter arc from the top (0, beta + gamma) to (alpha, beta), then straight lines through
        # the centre (0, beta) back to the top: a pie slice with two sharp corners
        s = np.linspace(0.0, 0.5 * np.pi, n_arc)
        arc = np.column_stack([a * np.sin(s), b + g * np.cos(s)])
        return np.vstack([arc, [[0.0, b]], arc[:1]])
    raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")


def reference_path(shape: str, t, d_mm: int = 25, period_s: float = ELLIPSE_PERIOD_S,
                   phase: float = 0.0) -> np.ndarray:
    """Tip reference (x, y) in mm, shape (T, 2), for ``shape`` in :data:`SHAPES`.

    The ellipse is (2.27). The half and quarter ellipses (Section 2.2.11; their exact form is not
    printed) are traversed at constant speed along the closed path, one lap per ``period_s``.
    ``phase`` is a fraction of a period added to t/period_s (0.5 = 180 degrees).
    """
    t = np.asarray(t, dtype=float)
    if period_s <= 0:
        raise ValueError(f"period_s must be positive, got {period_s}")
    if shape == "ellipse":
        return ellipse(t + phase * period_s, d_mm, period_s)
    verts = _shape_vertices(shape, d_mm)
    return _closed_polyline_at_constant_speed(verts, t / period_s + phase)


def _parse_sinusoids(text: str) -> list[tuple[float, float]]:
    """(amplitude, angular frequency rad/s) per channel from the seed's "a*sin(c*pi*t/T)" text."""
    terms = re.findall(r"([0-9.]+)\*sin\(([0-9.]*)\*?pi\*t/([0-9.]+)\)", text)
    if not terms:
        raise ValueError(f"cannot parse sinusoid text {text!r}")
    return [(float(a), (float(c) if c else 1.0) * np.pi / float(T)) for a, c, T in terms]


#: (amplitude, rad/s) per channel of the disturbance (2.28) and the noise (2.29), read from the
#: published values.
DISTURBANCE_TERMS: list[tuple[float, float]] = _parse_sinusoids(_REF["disturbance_eq_2_28"])
NOISE_TERMS: list[tuple[float, float]] = _parse_sinusoids(_REF["noise_eq_2_29"])


def _sinusoids(terms, t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    return np.column_stack([a * np.sin(w * t) for a, w in terms])


def disturbance(t) -> np.ndarray:
    """Input disturbance d(t) of (2.28), shape (T, 2), in input units (PWM counts)."""
    return _sinusoids(DISTURBANCE_TERMS, t)                                  # (2.28)


def noise(t) -> np.ndarray:
    """Measurement noise n(t) of (2.29), shape (T, 2), in output units (rad, mm)."""
    return _sinusoids(NOISE_TERMS, t)                                        # (2.29)


#: Angular frequencies (rad/s) of the sinusoids in (2.28) and (2.29).
DISTURBANCE_FREQS_RAD_S: tuple[float, ...] = tuple(w for _, w in DISTURBANCE_TERMS)
NOISE_FREQS_RAD_S: tuple[float, ...] = tuple(w for _, w in NOISE_TERMS)
