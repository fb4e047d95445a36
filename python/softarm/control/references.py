"""Reference configurations (v-bar, u-bar) for the tracking controller, Section 3.1.3.

A reference is evaluated at a time ``t`` [s] and returns a :class:`ReferenceSample`: strains
``v`` [-], curvatures ``u`` [1/m] and their first and second time derivatives at the N + 1 nodes
(arrays (N+1, 3), local frame), plus optionally the cross-section area ratio A / A0 per node that
the deformation implies ((3.27), (3.28)).

Generators of the dissertation's four cases:

* :func:`bending` (3.23)-(3.24), :func:`torsion` (3.25), :func:`shear` (3.26) with the area update
  of Errata E5 (v_z = 1 and A = A0 / |v|, because (3.27) is singular when both shear references
  vanish and (3.26)'s v_z = 0 means zero axial stretch), :func:`extension` (3.28) with A = A0 / v_z.
* Errata E6: the printed frequencies "22 Hz" and "2 pi / 120 Hz" are angular frequencies [rad/s].

User references: :class:`FunctionReference` (callables of (t, s)) and :class:`ArrayReference`
(samples on a time grid); both validate shapes and reject NaN/inf with a ValueError naming the
offending input.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softarm.node_arrays import node_rows

__all__ = [
    "ArrayReference",
    "FunctionReference",
    "Reference",
    "ReferenceSample",
    "bending",
    "constant",
    "extension",
    "shear",
    "torsion",
]

OMEGA_SLOW = 2.0 * np.pi / 120.0  # [rad/s] of (3.23)-(3.25), (3.28) (Errata E6)


@dataclass
class ReferenceSample:
    """Reference at one time: arrays (N+1, 3) in the local frame; ``area_ratio`` (N+1,) or None."""

    v: np.ndarray
    v_t: np.ndarray
    v_tt: np.ndarray
    u: np.ndarray
    u_t: np.ndarray
    u_tt: np.ndarray
    area_ratio: np.ndarray | None = None


def _check_rows(name: str, a, n_nodes: int) -> np.ndarray:
    return node_rows(f"reference {name}", a, n_nodes, broadcast=False)


class Reference:
    """Base class: subclasses implement :meth:`sample` returning a validated sample.

    Parameters
    ----------
    s : array (N+1,)
        Arc length of the nodes [m].
    """

    def __init__(self, s):
        s = np.asarray(s, dtype=float)
        if s.ndim != 1 or s.size < 3 or not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0):
            raise ValueError("s must be a strictly increasing finite array of N+1 >= 3 arc lengths [m]")
        self.s = s
        self.n_nodes = s.size

    def _raw(self, t: float) -> dict:
        raise TypeError(f"{type(self).__name__} must implement _raw(t)")

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s] (validated: shapes (N+1, 3), finite values)."""
        if not np.isfinite(t):
            raise ValueError(f"t must be finite, got {t}")
        raw = self._raw(float(t))
        if getattr(self, "_trusted", False):  # built-in closed forms: finite, right shapes
            return ReferenceSample(raw["v"], raw["v_t"], raw["v_tt"], raw["u"], raw["u_t"],
                                   raw["u_tt"], raw.get("area_ratio"))
        nn = self.n_nodes
        out = {}
        for key in ("v", "v_t", "v_tt", "u", "u_t", "u_tt"):
            out[key] = _check_rows(key, raw[key], nn)
        area = raw.get("area_ratio")
        if area is not None:
            area = np.broadcast_to(np.asarray(area, dtype=float), (nn,)).copy()
            if not np.all(np.isfinite(area)) or np.any(area <= 0):
                raise ValueError("reference area_ratio must be positive and finite")
        return ReferenceSample(area_ratio=area, **out)

    __call__ = sample


def _zeros(nn):
    return np.zeros((nn, 3))


def _straight(nn):
    v = np.zeros((nn, 3))
    v[:, 2] = 1.0
    return v


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


class _Analytic(Reference):
    """A reference given by a closed-form function of (t, s) with its derivatives."""

    def __init__(self, s, fn: Callable[[float, np.ndarray], dict]):
        super().__init__(s)
        self._fn = fn
        self._trusted = True

    def _raw(self, t):
        return self._fn(t, self.s)


def bending(s, length: float, amplitude_scale: float = 1.0, omega: float = OMEGA_SLOW) -> Reference:
    """Bending reference (3.23)-(3.24): u_x = 30 a (s/L) sin(w t), u_y = 40 a (s/L) cos(w t) on
    nodes k <= N/2 and with (s - L)/L beyond; u_z = 0, v = (0, 0, 1).

    ``amplitude_scale`` a multiplies 30 and 40 [1/m] (10 for the silicone arm); ``omega`` [rad/s].
    """
    s = np.asarray(s, dtype=float)
    N = s.size - 1
    shape = np.where(np.arange(N + 1) <= N // 2, s / length, (s - length) / length)[:, None]
    amp = amplitude_scale * np.array([30.0, 40.0, 0.0])
    v0, z0 = _frozen(_straight(N + 1)), _frozen(_zeros(N + 1))

    def fn(t, s_):
        sn, cs = np.sin(omega * t), np.cos(omega * t)
        g = shape * amp
        return {"v": v0, "v_t": z0, "v_tt": z0, "u": g * np.array([sn, cs, 0.0]),
                "u_t": g * (omega * np.array([cs, -sn, 0.0])),
                "u_tt": g * (-omega**2 * np.array([sn, cs, 0.0]))}

    return _Analytic(s, fn)


def torsion(s, length: float, amplitude_scale: float = 1.0, omega: float = OMEGA_SLOW) -> Reference:
    """Torsion reference (3.25): u_z = 60 a (s/L) cos(w t) [1/m], u_x = u_y = 0, v = (0, 0, 1)."""
    s = np.asarray(s, dtype=float)
    g = (amplitude_scale * 60.0 * s / length)[:, None] * np.array([0.0, 0.0, 1.0])
    v0, z0 = _frozen(_straight(s.size)), _frozen(_zeros(s.size))

    def fn(t, s_):
        c, sn = np.cos(omega * t), np.sin(omega * t)
        return {"v": v0, "v_t": z0, "v_tt": z0, "u": g * c, "u_t": g * (-omega * sn),
                "u_tt": g * (-omega**2 * c)}

    return _Analytic(s, fn)


def shear(s, length: float, amplitude: float = 4.0, c: float = 1.0 / (2.0 * np.pi),
          wavelength: float | None = None) -> Reference:
    """Shear reference (3.26): v_x = v_y = A sin(w (t - 1 + s/L)), w = 2 pi c / lambda [rad/s].

    Errata E5: v_z = 1 (the printed v_z = 0 would mean zero axial stretch) and the area follows
    volume preservation, A = A0 / |v| (the printed (3.27), A0 / sqrt(v_x^2 + v_y^2), is singular
    when both shear components vanish). Defaults: amplitude 4, c = 1/(2 pi) m/s, lambda = L
    (w = 1/L rad/s, about 22 rad/s for the hydrogel arm, Errata E6); the silicone arm uses
    amplitude 40 and its own L (w 10x smaller).
    """
    s = np.asarray(s, dtype=float)
    lam = length if wavelength is None else float(wavelength)
    omega = 2.0 * np.pi * c / lam

    def fn(t, s_):
        nn = s_.size
        ph = omega * (t - 1.0 + s_ / length)
        v, vt, vtt = _straight(nn), _zeros(nn), _zeros(nn)
        for i in (0, 1):
            v[:, i] = amplitude * np.sin(ph)
            vt[:, i] = amplitude * omega * np.cos(ph)
            vtt[:, i] = -amplitude * omega**2 * np.sin(ph)
        area = 1.0 / np.linalg.norm(v, axis=1)  # E5: A = A0 / |v|
        return {"v": v, "v_t": vt, "v_tt": vtt, "u": _zeros(nn), "u_t": _zeros(nn), "u_tt": _zeros(nn),
                    "area_ratio": area}

    ref = _Analytic(s, fn)
    ref.omega = omega
    return ref


def extension(s, mean: float = 0.75, amplitude: float = 0.25, omega: float = OMEGA_SLOW) -> Reference:
    """Extension reference (3.28): v_z = mean + amplitude cos(w t), v_x = v_y = 0, with the
    isovolumetric area update A = A0 / v_z."""
    s = np.asarray(s, dtype=float)
    if mean - abs(amplitude) <= 0:
        raise ValueError("extension needs mean - |amplitude| > 0 (v_z must stay positive)")
    nn = s.size
    ez = np.zeros((nn, 3))
    ez[:, 2] = 1.0
    z0 = _frozen(_zeros(nn))

    def fn(t, s_):
        vz = mean + amplitude * np.cos(omega * t)
        return {"v": ez * vz, "v_t": ez * (-amplitude * omega * np.sin(omega * t)),
                "v_tt": ez * (-amplitude * omega**2 * np.cos(omega * t)), "u": z0, "u_t": z0,
                "u_tt": z0, "area_ratio": np.full(nn, 1.0 / vz)}

    return _Analytic(s, fn)


def constant(s, v=None, u=None) -> Reference:
    """A static reference: v (3,) or (N+1, 3) [-] (default (0, 0, 1)), u likewise [1/m] (default 0)."""
    s = np.asarray(s, dtype=float)
    nn = s.size
    vv = _straight(nn) if v is None else np.broadcast_to(np.asarray(v, dtype=float), (nn, 3)).copy()
    uu = _zeros(nn) if u is None else np.broadcast_to(np.asarray(u, dtype=float), (nn, 3)).copy()
    _check_rows("v", vv, nn)
    _check_rows("u", uu, nn)
    return _Analytic(s, lambda t, s_: {"v": vv, "v_t": _zeros(nn), "v_tt": _zeros(nn), "u": uu,
                                           "u_t": _zeros(nn), "u_tt": _zeros(nn)})


class FunctionReference(Reference):
    """A user reference from callables ``v(t, s)``, ``u(t, s)`` returning (N+1, 3) arrays.

    Derivatives: pass ``v_t``, ``v_tt``, ``u_t``, ``u_tt`` callables, or leave them None for
    central differences in time with step ``h`` [s]. ``area_ratio(t, s)`` -> (N+1,) is optional.
    Missing v means (0, 0, 1) everywhere, missing u means 0.
    """

    def __init__(self, s, v=None, u=None, *, v_t=None, v_tt=None, u_t=None, u_tt=None,
                 area_ratio=None, h: float = 1e-4):
        super().__init__(s)
        for name, f in (("v", v), ("u", u), ("v_t", v_t), ("v_tt", v_tt), ("u_t", u_t),
                        ("u_tt", u_tt), ("area_ratio", area_ratio)):
            if f is not None and not callable(f):
                raise TypeError(f"{name} must be a callable (t, s) -> array, got {type(f).__name__}")
        if not (np.isfinite(h) and h > 0):
            raise ValueError(f"h must be a positive time step [s], got {h}")
        nn = self.n_nodes
        self._v = v if v is not None else (lambda t, s_: _straight(nn))
        self._u = u if u is not None else (lambda t, s_: _zeros(nn))
        self._d = {"v_t": v_t, "v_tt": v_tt, "u_t": u_t, "u_tt": u_tt}
        self._area = area_ratio
        self.h = h

    def _eval(self, f, name, t):
        return _check_rows(name, f(t, self.s), self.n_nodes)

    def _raw(self, t):
        h = self.h
        out = {"v": self._eval(self._v, "v", t), "u": self._eval(self._u, "u", t)}
        for key, f in (("v", self._v), ("u", self._u)):
            if self._d[key + "_t"] is not None:
                out[key + "_t"] = self._eval(self._d[key + "_t"], key + "_t", t)
            else:
                out[key + "_t"] = (self._eval(f, key, t + h) - self._eval(f, key, t - h)) / (2 * h)
            if self._d[key + "_tt"] is not None:
                out[key + "_tt"] = self._eval(self._d[key + "_tt"], key + "_tt", t)
            else:
                out[key + "_tt"] = (self._eval(f, key, t + h) - 2 * out[key]
                                    + self._eval(f, key, t - h)) / h**2
        if self._area is not None:
            out["area_ratio"] = self._area(t, self.s)
        return out


class ArrayReference(Reference):
    """A user reference sampled on a time grid, linearly interpolated in time.

    Parameters
    ----------
    s : array (N+1,)
        Node arc lengths [m].
    t : array (T,)
        Strictly increasing sample times [s], T >= 3.
    v, u : array (T, N+1, 3), optional
        Strains [-] and curvatures [1/m]; missing v is (0, 0, 1), missing u is 0.
    area_ratio : array (T, N+1), optional
        A / A0 per node.

    Derivatives come from second-order finite differences on the grid (numpy.gradient); outside
    [t0, t_end] the reference is held at the end values with zero derivatives.
    """

    def __init__(self, s, t, v=None, u=None, area_ratio=None):
        super().__init__(s)
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 3 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("t must be a strictly increasing finite array of T >= 3 times [s]")
        nn, T = self.n_nodes, t.size
        self.t = t

        def grid(name, a, default):
            if a is None:
                return np.broadcast_to(default, (T, nn, 3)).copy()
            arr = np.asarray(a, dtype=float)
            if arr.shape != (T, nn, 3):
                raise ValueError(f"reference {name} must have shape (T, N+1, 3) = ({T}, {nn}, 3), "
                                 f"got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"reference {name} contains NaN or inf")
            return arr

        self._g = {"v": grid("v", v, _straight(nn)), "u": grid("u", u, _zeros(nn))}
        for key in ("v", "u"):
            d1 = np.gradient(self._g[key], t, axis=0, edge_order=2)
            self._g[key + "_t"] = d1
            self._g[key + "_tt"] = np.gradient(d1, t, axis=0, edge_order=2)
        self._area = None
        if area_ratio is not None:
            a = np.asarray(area_ratio, dtype=float)
            if a.shape != (T, nn) or not np.all(np.isfinite(a)) or np.any(a <= 0):
                raise ValueError(f"area_ratio must be positive, finite, shape (T, N+1) = ({T}, {nn})")
            self._area = a

    def _raw(self, t):
        tt = self.t
        if t <= tt[0] or t >= tt[-1]:
            i = 0 if t <= tt[0] else -1
            out = {k: self._g[k][i] for k in ("v", "u")}
            out.update({k: np.zeros_like(self._g["v"][0]) for k in ("v_t", "v_tt", "u_t", "u_tt")})
            out["area_ratio"] = None if self._area is None else self._area[i]
            return out
        i = int(np.searchsorted(tt, t)) - 1
        w = (t - tt[i]) / (tt[i + 1] - tt[i])
        out = {k: (1 - w) * g[i] + w * g[i + 1] for k, g in self._g.items()}
        out["area_ratio"] = None if self._area is None else (1 - w) * self._area[i] + w * self._area[i + 1]
        return out
