"""A silicone arm that differs from the controller's model, on a virtual clock.

For the robustness study of Section 3.3's controller (many draws, faster than real time) the
plant is a :class:`softarm.plant.SimulatedArm` of a perturbed arm behind the imperfections of
the rig, each drawn from the ranges of issue 12:

- material and mass: E x (1 + U(-15 %, 15 %)), density x (1 + U(-10 %, 10 %));
- regulators: first-order lag tau_r dp/dt = p_d - p, tau_r ~ U(0.1, 0.3) s, integrated exactly
  over each plant step (a 0-300 kPa regulator, commands clipped to its range);
- motion capture: a latency ~ U(5, 10) ms (poses interpolated in time between plant steps),
  Gaussian position noise 0.2 mm per axis, orientation noise of the same marker noise over a
  20 mm marker cluster (0.01 rad per axis), and each rigid body's pivot 2 mm away from the
  backbone in a random direction of its tip frame (the marker offset).

Measurements follow the rig's layout: ``"mocap"`` (S, 7) positions [m] and quaternions
(x, y, z, w) of the segment tips, and ``"<actuator>.pressure"`` (4,) [Pa], the regulators'
measured pressures. The twin (softarm.hardware) serves the same through the real protocols in
real time; this class is its virtual-clock stand-in for studies.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from softarm.arms import silicone as S
from softarm.plant import Environment, SimulatedArm

__all__ = ["Mismatch", "PerturbedArm", "rotation_to_quaternion_xyzw"]


@dataclass(frozen=True)
class Mismatch:
    """One draw of the plant's differences from the model (dimensionless factors, SI units)."""

    E_factor: float = 1.0
    mass_factor: float = 1.0
    regulator_lag_s: float = 0.0
    latency_s: float = 0.0
    position_noise_m: float = 0.0
    rotation_noise_rad: float = 0.0
    marker_offset_m: float = 0.0
    seed: int = 0

    @classmethod
    def draw(cls, rng: np.random.Generator, seed: int | None = None) -> Mismatch:
        """A random draw from issue 12's ranges."""
        return cls(E_factor=1 + rng.uniform(-0.15, 0.15), mass_factor=1 + rng.uniform(-0.1, 0.1),
                   regulator_lag_s=rng.uniform(0.1, 0.3), latency_s=rng.uniform(0.005, 0.010),
                   position_noise_m=2e-4, rotation_noise_rad=2e-4 / 0.02, marker_offset_m=2e-3,
                   seed=int(rng.integers(2**31)) if seed is None else seed)

    def as_record(self) -> dict:
        return asdict(self)


def rotation_to_quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (x, y, z, w), w >= 0, of rotation matrices (..., 3, 3)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(R, dtype=float)).as_quat()
    return np.where(q[..., 3:4] < 0, -q, q)


def _small_rotation(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (k, 3, 3) of rotation vectors v (k, 3) (Rodrigues)."""
    th = np.linalg.norm(v, axis=1)
    out = np.empty((len(v), 3, 3))
    for i, (w, t) in enumerate(zip(v, th)):
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0.0]])
        if t < 1e-12:
            out[i] = np.eye(3) + K
        else:
            out[i] = np.eye(3) + np.sin(t) / t * K + (1 - np.cos(t)) / t**2 * K @ K
    return out


class PerturbedArm:
    """A Plant: the silicone arm with a :class:`Mismatch`, on a virtual clock.

    Parameters
    ----------
    mismatch : Mismatch
    dt : float
        Plant time step [s] (finer than the control period, so latencies and lags resolve).
    reading : str
        Geometry reading of Table 3.4 (softarm.arms.silicone).
    N_per_segment : int
    """

    def __init__(self, mismatch: Mismatch, dt: float, reading: str = S.DEFAULT_READING,
                 N_per_segment: int = 10):
        g = S.geometry(reading)
        self.mismatch = mm = mismatch
        self.rod = S.arm_rod(reading, N_per_segment, E=g.E * mm.E_factor,
                             density=g.density * mm.mass_factor)
        self.chambers = S.chambers(reading)
        self.arm = SimulatedArm(self.rod, self.chambers, Environment(gravity=(0.0, 0.0, -9.81)),
                                sensors=[], dt=dt, out_of_range="clip")
        L0 = g.segment_length
        N = self.rod.N
        self._tips = np.array([int(round((i + 1) * L0 / self.rod.length * N))
                               for i in range(len(self.chambers))])
        self._rng = np.random.default_rng(mm.seed)
        d = self._rng.normal(size=(len(self._tips), 3))
        self._offset = mm.marker_offset_m * d / np.linalg.norm(d, axis=1, keepdims=True)
        self.reset()

    @property
    def t(self) -> float:
        return self.arm.t

    @property
    def dt(self) -> float:
        return self.arm.dt

    def reset(self) -> None:
        """At rest, hanging in static equilibrium at zero pressure (as the rig starts)."""
        self.arm.reset()
        self.arm.solve_static()
        self._setpoint = {c.name: c.rest_input() for c in self.chambers}
        self._pressure = {c.name: c.rest_input() for c in self.chambers}
        self._history = [(self.arm.t, self._tip_frames())]

    def _tip_frames(self):
        sim = self.arm.simulator
        return sim.p[self._tips].copy(), sim.R[self._tips].copy()

    def apply(self, commands) -> None:
        for c in self.chambers:
            if c.name in commands:
                self._setpoint[c.name] = c.saturate(commands[c.name])[0]

    def advance(self, until: float) -> None:
        lag = self.mismatch.regulator_lag_s
        dt = self.dt
        n = int(np.ceil((until - self.t) / dt - 1e-3))
        a = np.exp(-dt / lag) if lag > 0 else 0.0
        for _ in range(max(n, 0)):
            # regulators: exact first-order response over the step, held as the step's input
            for c in self.chambers:
                p = self._setpoint[c.name] + (self._pressure[c.name] - self._setpoint[c.name]) * a
                self._pressure[c.name] = p
            self.arm.apply(self._pressure)
            self.arm.advance(self.t + dt)
            self._history.append((self.arm.t, self._tip_frames()))
        keep = max(4, int(np.ceil(self.mismatch.latency_s / dt)) + 3)
        del self._history[:-keep]

    def _delayed_frames(self):
        t_seen = self.t - self.mismatch.latency_s
        hist = self._history
        for (t0, (p0, R0)), (t1, (p1, R1)) in zip(hist[-2::-1], hist[:0:-1]):
            if t0 <= t_seen <= t1:
                w = (t_seen - t0) / (t1 - t0) if t1 > t0 else 0.0
                # positions linear in time; the rotation of the nearer sample (< half a step)
                return (1 - w) * p0 + w * p1, (R0 if w < 0.5 else R1)
        return hist[0][1]

    def measure(self) -> dict[str, np.ndarray]:
        mm = self.mismatch
        p, R = self._delayed_frames()
        p = p + np.einsum("kij,kj->ki", R, self._offset)            # marker pivot offset
        if mm.position_noise_m > 0:
            p = p + self._rng.normal(0.0, mm.position_noise_m, p.shape)
        if mm.rotation_noise_rad > 0:
            R = R @ _small_rotation(self._rng.normal(0.0, mm.rotation_noise_rad, (len(R), 3)))
        out = {"t": np.asarray(self.t),
               "mocap": np.hstack([p, rotation_to_quaternion_xyzw(R)])}
        for c in self.chambers:
            out[f"{c.name}.pressure"] = self._pressure[c.name].copy()
        out["node_p"] = self.arm.simulator.p.copy()
        return out
