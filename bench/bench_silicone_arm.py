"""Cost of the silicone arm's loop: one Cosserat step of the arm, one call of Algorithm 5.

    python bench/bench_silicone_arm.py [--duration 10]

Prints JSON records: ``{"bench": "arm_step", "dt_s", "us_per_step", "iterations_per_step"}`` for
the hanging arm (N = 20) bending under its chambers at the twin's step (1/240 s) and the control
period (1/60 s), and ``{"bench": "controller_call", "median_ms", "p99_ms", "calls"}`` for the
controller on the ideal loop of (3.44). Run it on a quiet machine for the real-time budget
(half the 60 Hz period: 8.3 ms); the load average is in every record.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per case")
    args = ap.parse_args()
    import softarm
    from softarm.arms import silicone as S
    from softarm.arms import silicone_references as SR
    from softarm.arms.perturbed_arm import hanging_arm
    from softarm.experiments.silicone_arm import _TimedController, controller_for

    load = os.getloadavg()[0]
    out = []
    g = S.geometry()
    for dt in (1 / 240, 1 / 60):
        arm = hanging_arm(dt=dt)
        arm.reset()
        n = int(round(args.duration / dt))
        its = []
        t0 = time.perf_counter()
        for k in range(n):
            p = g.bending_pressure(7.5) * min(1.0, k * dt / 5.0)
            arm.apply({"segment1": [p, p, 0.0, 0.0]})
            arm.advance(arm.t + dt)
            its.append(arm.simulator.last_report["iterations"])
        wall = time.perf_counter() - t0
        out.append({"bench": "arm_step", "dt_s": dt, "N": arm.rod.N, "steps": n,
                    "us_per_step": 1e6 * wall / n, "iterations_per_step": float(np.mean(its)),
                    "load_average": load})
    ctl = _TimedController(controller_for(60.0))
    softarm.run(hanging_arm(dt=1 / 60), ctl, SR.bending_y(), duration=args.duration, rate_hz=60.0)
    c = np.asarray(ctl.compute_s) * 1e3
    out.append({"bench": "controller_call", "rate_hz": 60.0, "calls": int(c.size),
                "median_ms": float(np.median(c)), "p99_ms": float(np.percentile(c, 99)),
                "load_average": load})
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
