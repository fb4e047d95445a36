"""Soft voxel actuators (SVAs): the voltage -> force model of Section 3.2.3, (3.31)-(3.32).

Each SVA is a second-order linear system in its tensile force f [N],

    f'' + b1(V) f' + b2(V) f = b0(V) * u                                         (3.31)
    b0 = d11 V + d12,   b1 = d21 V^2 + d22,   b2 = d31 V + d32                     (3.32)

whose step response from rest is the corrected (3.31) of DESIGN.md E2,
f(t) = b0/b2 (1 - e^(-b1 t/2) (cosh(w t) + b1 sinh(w t) / (2 w))), w = sqrt(b1^2/4 - b2),
valid over-damped (w real), critically damped (w = 0) and under-damped (w imaginary: cos, sin).

Heating and cooling (a choice the dissertation leaves open, E2): while a voltage V > 0 is applied,
the poles (b1, b2) and the drive b0 are those of V. When the voltage is switched off the SVA
cools with the poles of the last voltage it was heated with and zero drive, so an on/off pulse
is exactly the step response minus the delayed step response (the linear superposition a
black-box transfer-function fit implies). Taking the V = 0 coefficients instead (d22, d32) would
give a cooling time constant of 1/(d32/d22) ~ 780 s and a steady force b0/b2 = -2 N, which the
measured cooling of Fig. 3.9 does not show.

The force is a tension: the reported force is max(f, 0) (below V ~ 0.17 V, b0 < 0 and the fit
would ask the voxel to push).

The advance over a time step dt with the voltage held is exact (matrix exponential of the 2x2
system), so the result does not depend on dt for piecewise-constant voltages.

Units: volts, seconds, newtons. Arrays of SVAs have shape (k,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softarm.published import section

V_MAX = 3.7  # [V] upper end of the operating range 25-32 deg C (Section 3.2.3)
COEFFICIENTS = ("d11", "d12", "d21", "d22", "d31", "d32")


@dataclass(frozen=True)
class SVAForceModel:
    """Coefficients d_ij of (3.32) and the voltage range.

    Parameters
    ----------
    d11, d12 : float
        b0 = d11 V + d12 [N/s^2 per V, N/s^2].
    d21, d22 : float
        b1 = d21 V^2 + d22 [1/s per V^2, 1/s].
    d31, d32 : float
        b2 = d31 V + d32 [1/s^2 per V, 1/s^2].
    v_max : float
        Highest voltage allowed [V].
    """

    d11: float
    d12: float
    d21: float
    d22: float
    d31: float
    d32: float
    v_max: float = V_MAX

    @classmethod
    def published(cls) -> SVAForceModel:
        """Table 3.2 (read from seed_values.json)."""
        sec = section("hydrogel_arm_ch3_2")["sva_force_model_eq_3_31_3_32"]
        lo, hi = sec["voltage_range_V"]
        if lo != 0.0:
            raise ValueError(f"seed voltage range must start at 0 V, got {lo}")
        return cls(**{k: float(sec["table_3_2"][k]) for k in COEFFICIENTS}, v_max=float(hi))

    @classmethod
    def from_vector(cls, d, v_max: float = V_MAX) -> SVAForceModel:
        """From an array (6,) ordered as :data:`COEFFICIENTS`."""
        d = np.asarray(d, dtype=float)
        if d.shape != (6,):
            raise ValueError(f"d must have 6 entries {COEFFICIENTS}, got shape {d.shape}")
        return cls(*map(float, d), v_max=v_max)

    def vector(self) -> np.ndarray:
        """(6,) array ordered as :data:`COEFFICIENTS`."""
        return np.array([getattr(self, k) for k in COEFFICIENTS])

    def check_voltage(self, voltage, name: str = "voltage") -> np.ndarray:
        """Return ``voltage`` as a float array; raise ValueError outside [0, v_max] V."""
        v = np.asarray(voltage, dtype=float)
        bad = ~np.isfinite(v) | (v < 0.0) | (v > self.v_max)
        if np.any(bad):
            i = np.flatnonzero(np.atleast_1d(bad))[0]
            raise ValueError(f"{name}[{i}] = {np.atleast_1d(v)[i]!r} V outside the SVA operating "
                             f"range [0, {self.v_max}] V (Section 3.2.3)")
        return v

    def coefficients(self, voltage):
        """(b0, b1, b2) of (3.32) at ``voltage`` [V] (any shape)."""
        v = self.check_voltage(voltage)
        return (self.d11 * v + self.d12, self.d21 * v**2 + self.d22, self.d31 * v + self.d32)

    def steady_force(self, voltage) -> np.ndarray:
        """Final force b0/b2 [N] of a held voltage (clipped at 0: a tension)."""
        b0, _, b2 = self.coefficients(voltage)
        return np.maximum(b0 / b2, 0.0)

    def step_response(self, voltage: float, t) -> np.ndarray:
        """Corrected (3.31), E2: force [N] at times ``t`` [s] (shape (T,)) after a step to
        ``voltage`` from rest, f(t < 0) = 0; unclipped (may be < 0 below ~0.17 V)."""
        b0, b1, b2 = self.coefficients(float(voltage))
        t = np.asarray(t, dtype=float)
        tt = np.maximum(t, 0.0)
        c, s = _damped_cosh_sinh(b1 / 2.0, b1 * b1 / 4.0 - b2, tt)
        f = b0 / b2 * (1.0 - (c + b1 / 2.0 * s))
        return np.where(t >= 0.0, f, 0.0)

    def pulse_response(self, voltage: float, t, duration: float) -> np.ndarray:
        """Force [N] for ``voltage`` on during [0, duration) then off (cooling), unclipped:
        the step response minus the delayed step response (the module's cooling rule)."""
        t = np.asarray(t, dtype=float)
        return self.step_response(voltage, t) - self.step_response(voltage, t - duration)


def _damped_cosh_sinh(a, w2, t):
    """e^(-a t) cosh(w t) and e^(-a t) sinh(w t) / w for w^2 = ``w2`` of any sign (w^2 < 0 gives
    cos and sin(|w| t) / |w|), computed without overflow for large t (a >= |w| here)."""
    a = np.asarray(a, dtype=float)
    w2 = np.asarray(w2, dtype=float)
    t = np.asarray(t, dtype=float)
    w = np.sqrt(np.abs(w2))
    wt = w * t
    small = wt < 1e-4
    wsafe = np.where(w > 0, w, 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        ep, em = np.exp((w - a) * t), np.exp(-(w + a) * t)
        ea = np.exp(-a * t)
        c = np.where(w2 >= 0, 0.5 * (ep + em), ea * np.cos(wt))
        s = np.where(w2 >= 0, 0.5 * (ep - em), ea * np.sin(wt)) / wsafe
        # near critical damping: cosh(w t) ~ 1 + w^2 t^2 / 2, sinh(w t)/w ~ t (1 + w^2 t^2 / 6)
        c = np.where(small, ea * (1.0 + w2 * t * t / 2.0), c)
        s = np.where(small, ea * t * (1.0 + w2 * t * t / 6.0), s)
    return c, s


class SVABank:
    """A set of SVAs advanced in time from an arbitrary voltage signal.

    Parameters
    ----------
    n : int
        Number of SVAs.
    model : SVAForceModel, optional
        Coefficients (default: Table 3.2).
    pairs : sequence of (i, j), optional
        SVA index pairs that share a segment (0-based). A command that puts a positive voltage
        on both SVAs of a pair raises ValueError (Section 3.2.2: a segment cannot shorten, so
        only one of its SVAs may be on).

    The state per SVA is (f, f') [N, N/s] plus the voltage whose poles it cools with. ``set_voltage``
    holds a voltage until the next call; ``advance(dt)`` integrates exactly over dt.
    """

    def __init__(self, n: int, model: SVAForceModel | None = None, pairs=()):
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n (number of SVAs) must be a positive integer, got {n!r}")
        self.n = int(n)
        self.model = model or SVAForceModel.published()
        self.pairs = [tuple(int(k) for k in p) for p in pairs]
        for p in self.pairs:
            if len(p) != 2 or not all(0 <= k < self.n for k in p) or p[0] == p[1]:
                raise ValueError(f"pairs must hold two distinct SVA indices in [0, {self.n}), "
                                 f"got {p}")
        self.reset()

    def reset(self) -> None:
        """All SVAs cold (zero force and rate), voltage 0, time 0."""
        self.t = 0.0
        self.state = np.zeros((self.n, 2))
        self.voltage = np.zeros(self.n)
        self._pole_voltage = np.zeros(self.n)

    def set_voltage(self, voltage) -> None:
        """Hold ``voltage`` [V], shape (n,), from now on. Raises ValueError outside [0, v_max]
        or when both SVAs of a segment pair are on."""
        v = self.model.check_voltage(np.asarray(voltage, dtype=float).reshape(-1))
        if v.shape != (self.n,):
            raise ValueError(f"voltage must have shape ({self.n},), got {v.shape}")
        for i, j in self.pairs:
            if v[i] > 0 and v[j] > 0:
                raise ValueError(f"SVAs {i} and {j} share a segment and cannot both be on "
                                 f"(got {v[i]} V and {v[j]} V; Section 3.2.2)")
        self.voltage = v.copy()
        on = v > 0
        self._pole_voltage = np.where(on, v, self._pole_voltage)

    @property
    def force(self) -> np.ndarray:
        """Tensile force per SVA [N], shape (n,), never negative."""
        return np.maximum(self.state[:, 0], 0.0)

    def advance(self, dt: float) -> np.ndarray:
        """Integrate exactly over ``dt`` [s] with the held voltages; returns the forces (n,)."""
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be >= 0 [s], got {dt}")
        m = self.model
        vp = self._pole_voltage
        on = self.voltage > 0
        b1 = m.d21 * vp**2 + m.d22
        b2 = m.d31 * vp + m.d32
        b0 = np.where(on, m.d11 * self.voltage + m.d12, 0.0)
        xss = b0 / b2
        a = b1 / 2.0
        # e^(A dt) = e^(-a dt) (cosh(w dt) I + sinh(w dt)/w (A + a I)), A = [[0, 1], [-b2, -b1]]
        c, s = _damped_cosh_sinh(a, a * a - b2, np.full(self.n, float(dt)))
        x0 = self.state[:, 0] - xss
        x1 = self.state[:, 1]
        self.state[:, 0] = xss + (c + a * s) * x0 + s * x1
        self.state[:, 1] = -b2 * s * x0 + (c - a * s) * x1
        self.t += float(dt)
        return self.force

    def simulate(self, t, voltage) -> np.ndarray:
        """Forces [N], shape (T, n), at sample times ``t`` (T,) for voltages ``voltage`` (T, n)
        held from each sample to the next (zero-order hold), starting from the current state."""
        t = np.asarray(t, dtype=float)
        volts = np.asarray(voltage, dtype=float).reshape(len(t), self.n)
        out = np.empty((len(t), self.n))
        for k in range(len(t)):
            if k > 0:
                self.advance(t[k] - t[k - 1])
            out[k] = self.force
            self.set_voltage(volts[k])
        return out
