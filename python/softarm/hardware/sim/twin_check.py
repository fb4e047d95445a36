"""The twin's reference arm and its closed-loop check (``softarm twin --check``).

The reference arm: a 0.2 m silicone-like rod (E = 1 MPa, radius 10 mm, Kelvin-Voigt damping
tau = 0.05 s) in two 0.1 m segments, each with four pressure chambers at (+-a, +-a), a = 4 mm,
area 20 mm^2 (8 regulator channels), rigid bodies at both segment tips. The check closes a loop
through the real protocols: :class:`TipBendingController` (feed-forward through the chambers'
exact inverse wrench map plus PI on the measured tip deflection) tracks a reference deflection
of the tip along x, with the same RigArm code a rig would use.
"""

from __future__ import annotations

import numpy as np

L_M = 0.2
RADIUS_M = 0.01
E_PA = 1.0e6
CHAMBER_OFFSET_M = 0.004
CHAMBER_AREA_M2 = 2e-5
BIAS_PA = 50e3        # common chamber pressure, keeps every chamber above zero

DEFAULT_RIG = {
    "rig": {"rate_hz": 50, "serial_timeout_s": 0.5, "frame_timeout_s": 2.0,
            "max_lost_frames": 10, "watchdog_ms": 150},
    "mocap": {"rate_hz": 100, "latency_s": 0.01, "noise_m": 2e-4, "dropout": 0.02, "seed": 1},
    "regulators": {"n_channels": 8, "full_scale_pa": 200e3, "tau_s": 0.05},
    "body": [{"id": 1, "name": "seg0_tip", "at_m": 0.1}, {"id": 2, "name": "seg1_tip", "at_m": 0.2}],
    "actuator": [{"name": "seg0", "device": "pressure", "channels": [0, 1, 2, 3]},
                 {"name": "seg1", "device": "pressure", "channels": [4, 5, 6, 7]}],
}


def default_rig():
    """The reference arm's rig file (same as examples/rigs/twin_two_segment.toml)."""
    from ..runtime.rig_config import parse_rig

    return parse_rig(DEFAULT_RIG)


def default_actuators():
    """The two segments' chambers: PneumaticChambers ``seg0`` over [0, 0.1] m and ``seg1``
    over [0.1, 0.2] m, offsets (k, 2) numbered as the dissertation's (3.41)."""
    from softarm.actuators import PneumaticChambers

    a = CHAMBER_OFFSET_M
    offsets = [[-a, a], [a, a], [-a, -a], [a, -a]]
    return [PneumaticChambers(f"seg{i}", (0.1 * i, 0.1 * (i + 1)), offsets, CHAMBER_AREA_M2,
                              pressure_range=(0.0, 2.0e5)) for i in range(2)]


def default_arm(dt: float = 5e-3, N: int = 10):
    """The reference arm as a SimulatedArm (no gravity: it bends in the horizontal plane)."""
    from softarm.plant import ActuatorStates, SimulatedArm, TipPoses
    from softarm.rod import Rod

    rod = Rod(length=L_M, N=N, E=E_PA, G=E_PA / 3, density=1000.0, radius=RADIUS_M, tau=0.05)
    return SimulatedArm(rod, default_actuators(), sensors=[TipPoses(at=[0.1, 0.2]),
                                                           ActuatorStates()], dt=dt)


def curvature_for_deflection(x_m: float, length_m: float = L_M) -> float:
    """Curvature k [1/m] of the constant-curvature arc whose tip is ``x_m`` off the axis:
    (1 - cos kL) / k = x, solved by Newton from the small-angle value 2 x / L^2."""
    k = 2.0 * x_m / length_m**2
    for _ in range(20):
        if abs(k) < 1e-12:
            return 0.0
        f = (1 - np.cos(k * length_m)) / k - x_m
        df = (length_m * np.sin(k * length_m) * k - (1 - np.cos(k * length_m))) / k**2
        step = f / df
        k -= step
        if abs(step) < 1e-12:
            break
    return float(k)


class TipBendingController:
    """Track a tip deflection along x [m] with both segments bent alike.

    Feed-forward: the curvature of the arc through the reference (:func:`curvature_for_deflection`),
    as a backbone moment ``M_y = E I k`` that :meth:`PneumaticChambers.inverse_wrench` maps to
    chamber pressures (the corrected (3.40)-(3.42)), on top of a common bias. Feedback: PI on
    the measured tip deflection (``tip_pose`` of the last body), in curvature units. Commands
    are clipped to the chambers' pressure range.

    The reference is a dict: ``x_m`` (the deflection to track now [m]) and optionally
    ``x_ahead_m``, the reference a preview time ahead, used for the feed-forward so the
    regulators' lag, the arm's damping and the motion-capture latency are anticipated.
    """

    def __init__(self, actuators, kp_per_m: float = 20.0, ki_per_m_s: float = 40.0,
                 bias_pa: float = BIAS_PA) -> None:
        self.actuators = list(actuators)
        self.kp, self.ki, self.bias = float(kp_per_m), float(ki_per_m_s), float(bias_pa)
        self.EI = E_PA * np.pi * RADIUS_M**4 / 4
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.t_last: float | None = None

    def __call__(self, t: float, y, ref) -> dict[str, np.ndarray]:
        x_ref = float(ref["x_m"])
        x_ff = float(ref.get("x_ahead_m", x_ref))
        x = float(y["tip_pose"][-1, 0])
        if not np.isfinite(x):   # body not seen yet: feed-forward only
            x = x_ref
        dt = 0.0 if self.t_last is None else t - self.t_last
        self.t_last = t
        e = x_ref - x
        self.integral += e * dt
        k = curvature_for_deflection(x_ff) + self.kp * e + self.ki * self.integral
        out = {}
        for a in self.actuators:
            p = self.bias + a.inverse_wrench(0.0, 0.0, self.EI * k)
            lo, hi = a.input_range
            out[a.name] = np.clip(p, lo, hi)
        return out


def reference_deflection(t: float, amplitude_m: float = 0.03, period_s: float = 2.0) -> float:
    """The check's reference: a smooth tip excursion 0 -> amplitude -> 0 repeating [m]."""
    return float(amplitude_m * 0.5 * (1 - np.cos(2 * np.pi * t / period_s)))


class PreviewReference:
    """Reference sample ``{"x_m": x(t), "x_ahead_m": x(t + preview_s)}`` of a deflection
    profile ``x(t)`` [m] (default :func:`reference_deflection`)."""

    def __init__(self, profile=reference_deflection, preview_s: float = 0.1) -> None:
        self.profile, self.preview_s = profile, float(preview_s)

    def __call__(self, t: float) -> dict[str, float]:
        return {"x_m": self.profile(t), "x_ahead_m": self.profile(t + self.preview_s)}


def run_check(duration_s: float = 4.0, clock: str = "virtual", rig=None, progress=False) -> dict:
    """Run the closed loop through the twin and return a flat record: nrmse_percent of the
    measured tip deflection against the reference, cycles, deadline_misses, faults, and the
    twin's counters. Uses RigArm on the twin's pty and loopback addresses."""
    import softarm
    from softarm.metrics import nrmse_percent

    from ..faults import Fault
    from ..runtime.rig_arm import RigArm
    from .twin import Twin

    rig = rig or default_rig()
    arm = default_arm()
    faults: list[str] = []
    with Twin(arm, rig, clock=clock) as twin:
        acts = default_actuators()
        rig_arm = RigArm(twin.rig_config(), acts)
        try:
            res = softarm.run(rig_arm, TipBendingController(acts), PreviewReference(),
                              duration=duration_s, rate_hz=rig.rate_hz, progress=progress)
        except Fault as e:
            faults.append(f"{e.kind}: {e}")
            res = None
        finally:
            rig_arm.close()
        snap = twin.snapshot()
    rec = {"clock": clock, "duration_s": duration_s, "rate_hz": rig.rate_hz,
           "mocap_rate_hz": rig.mocap_rate_hz, "faults": faults,
           "twin_set_points": snap["set_points"], "twin_frames_sent": snap["frames_sent"],
           "twin_frames_dropped": snap["frames_dropped"], "twin_t_s": snap["t_s"],
           "twin_error": snap["error"]}
    if res is None:
        rec.update(nrmse_percent=float("nan"), cycles=0, deadline_misses=0)
        return rec
    x = res.measurements["tip_pose"][:, -1, 0]
    x_ref = res.references["x_m"].reshape(-1)
    # the first period is the start-up transient of the feedback (it starts at rest)
    skip = int(round(0.25 * len(x)))
    rec.update(nrmse_percent=nrmse_percent(x[skip:], x_ref[skip:]), cycles=res.meta["cycles"],
               deadline_misses=res.meta["deadline_misses"],
               wall_time_s=res.meta["wall_time_s"],
               max_abs_error_m=float(np.max(np.abs(x[skip:] - x_ref[skip:]))),
               reference_amplitude_m=float(np.ptp(x_ref)))
    rec["result"] = res
    return rec
