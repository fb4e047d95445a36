"""A soft segment with four pressure chambers under a feedback law, through softarm.run.

The controller turns a measured tip angle error into a bending moment (PI) and maps it to the
four chamber pressures with the chambers' exact inverse (the corrected (3.40)-(3.42)); the
result is saved as HDF5 and MCAP and plotted.

    python examples/one_loop_pneumatic.py [--out DIR] [--duration 3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import softarm
from softarm.actuators import PneumaticChambers
from softarm.plant import ActuatorStates, Environment, SimulatedArm, TipPoses
from softarm.rod import Rod


class TipAnglePI:
    """PI law on the tip's rotation about y [rad] -> chamber pressures [Pa]."""

    def __init__(self, chambers: PneumaticChambers, ei_over_l: float, rate_hz: float):
        self.chambers, self.k, self.dt = chambers, ei_over_l, 1.0 / rate_hz

    def reset(self) -> None:
        self.integral = 0.0

    def __call__(self, t, y, ref):
        q = y["tip_pose"][-1, 3:]                       # (w, x, y, z) of the tip
        err = ref - 2.0 * np.arctan2(q[2], q[0])
        self.integral += err * self.dt
        m_y = self.k * (0.5 * err + 5.0 * self.integral)
        return {"seg0": self.chambers.inverse_wrench(2.0, 0.0, m_y) + 3e4}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="one_loop_out")
    ap.add_argument("--duration", type=float, default=3.0)
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)

    L, r, E = 0.2, 0.01, 1e6
    rod = Rod(length=L, N=20, E=E, density=1000, radius=r, tau=0.05)
    d = 0.004
    seg = PneumaticChambers("seg0", span=(0, L), offsets=[[-d, d], [d, d], [-d, -d], [d, -d]],
                            areas=2e-5, pressure_range=(0, 3e5))
    arm = SimulatedArm(rod, [seg], Environment(gravity=(0, 0, -9.81)),
                       sensors=[TipPoses(at=[L / 2, L]), ActuatorStates()], dt=5e-3,
                       out_of_range="clip")
    ctl = TipAnglePI(seg, E * np.pi * r**4 / 4 / L, rate_hz=50)
    target = lambda t: -0.5 * min(t, 1.0)              # tip angle [rad], ramped over 1 s
    res = softarm.run(arm, ctl, target, duration=a.duration, rate_hz=50, progress=True)
    q = res.final_measurement["tip_pose"][-1, 3:]
    print(f"tip angle {2 * np.arctan2(q[2], q[0]):.4f} rad (target {target(a.duration):.4f}); "
          f"{res.meta['cycles']} cycles in {res.meta['wall_time_s']:.2f} s")
    for name in ("run.h5", "run.mcap"):
        res.save(out / name)
    res.plot(out / "run.png")
    print(f"wrote {out / 'run.h5'}, {out / 'run.mcap'}, {out / 'run.png'}")


if __name__ == "__main__":
    main()
