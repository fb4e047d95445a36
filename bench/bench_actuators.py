"""Actuators in the core: cost per time step and time-step convergence, as JSON records.

1. Cost: the soft rod of tests/actuators (L 0.2 m, r 1 cm, E 1 MPa, N 40, dt 1 ms, tau 5 ms)
   with four chambers over its proximal half, ringing after a tip force step; interleaved
   blocks in one process, median microseconds per step (see ``cost``).
2. Convergence in dt of the tip position at t = 0.4 s under a pressure oscillating at 3 Hz,
   for a chamber over the whole rod and over its proximal half, BDF2 (alpha 0) and alpha -0.45:
   the difference to the dt = 0.5 ms run at dt = 4, 2, 1 ms. A span end inside the rod should
   not lower the order.
3. The other boundary-value solvers of the build against multiple shooting with the span end
   inside the rod and without (``span_end_solvers``).

    python bench/bench_actuators.py [--blocks 7] [--steps 300]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import softarm
from softarm.actuators import PneumaticChambers
from softarm.plant import SimulatedArm, TipPoses
from softarm.rod import Rod

L = 0.2


def soft_rod(N: int) -> Rod:
    return Rod(length=L, N=N, E=1e6, G=1e6 / 3, density=1000.0, radius=0.01, tau=0.005)


def cost(blocks: int, steps: int) -> list[dict]:
    """Interleaved blocks of C++ steps (core.advance) of identical rods ringing after a tip
    force step: chambers registered but at zero force (the core skips them) versus at 1e-300 N
    (the same motion to rounding, through the actuator path of the integration); and, for the
    Python loop, the actuated arm stepped by SimulatedArm.apply + advance once per step."""
    r = 0.005

    def arm(tension: float | None) -> SimulatedArm:
        ch = PneumaticChambers("c", (0, L / 2), [[r, 0], [0, r], [-r, 0], [0, -r]], 2e-5,
                               pressure_range=(-1e6, 1e6))
        a = SimulatedArm(soft_rod(40), [ch], dt=1e-3)
        a.simulator.tip_force = (0.05, 0.0, 0.0)
        if tension is not None:
            a.simulator.native.set_actuator_tensions(0, np.full(4, tension))
        return a

    arms = {"actuators_skipped": arm(None), "actuators_in_integration": arm(1e-300),
            "python_apply_advance_each_step": arm(None)}
    per_step: dict[str, list[float]] = {k: [] for k in arms}
    for _ in range(blocks):
        for name, a in arms.items():
            t0 = time.perf_counter()
            if name == "python_apply_advance_each_step":
                for _ in range(steps):
                    a.apply({"c": [1e-300 / 2e-5] * 4})
                    a.advance(a.t + a.dt)
            else:
                a.simulator.native.advance(steps)
            per_step[name].append((time.perf_counter() - t0) / steps * 1e6)
    tips = {k: a.simulator.tip_position for k, a in arms.items()}
    same = max(np.linalg.norm(t - tips["actuators_skipped"]) for t in tips.values())
    return [{"bench": "actuator_step_cost", "case": name, "N": 40, "dt_s": 1e-3,
             "us_per_step": float(np.median(v)), "us_per_step_min": float(np.min(v)),
             "us_per_step_max": float(np.max(v)), "blocks": blocks, "steps_per_block": steps,
             "tip_difference_between_cases_m": float(same),
             "load_avg_1min": os.getloadavg()[0]} for name, v in per_step.items()]


def convergence() -> list[dict]:
    rows = []
    dts = (4e-3, 2e-3, 1e-3, 5e-4)
    for alpha in (0.0, -0.45):
        for span_name, span in (("whole_rod", (0, L)), ("proximal_half", (0, L / 2))):
            tips = []
            for dt in dts:
                ch = PneumaticChambers("c", span, [[0.005, 0]], 2e-5, pressure_range=(0, 1e6))
                arm = SimulatedArm(soft_rod(20), [ch], sensors=[TipPoses(at=[L])], dt=dt,
                                   alpha=alpha)
                res = softarm.run(arm, lambda t, y, r: {"c": [1e5 * np.sin(2 * np.pi * 3 * t) ** 2]},
                                  None, duration=0.4, rate_hz=250)
                tips.append(res.final_measurement["tip_pose"][0, :3])
            for dt, tip in zip(dts[:-1], tips[:-1]):
                rows.append({"bench": "actuator_dt_convergence", "alpha": alpha, "span": span_name,
                             "dt_s": dt, "tip_error_vs_dt_0p5ms_m": float(np.linalg.norm(tip - tips[-1]))})
    return rows


def span_end_solvers() -> list[dict]:
    """Tip difference to multiple shooting of the other boundary-value solvers (those this build
    has) under 100 kPa for 50 ms on a chamber at 5 mm over half the rod or the whole rod
    (tau 20 ms, dt 0.5 ms), at N = 20, 40, 80: an interior span end must not lower the order."""
    rows = []
    for span_name, span in (("proximal_half", (0, L / 2)), ("whole_rod", (0, L))):
        for N in (20, 40, 80):
            rod = Rod(length=L, N=N, E=1e6, G=1e6 / 3, density=1000.0, radius=0.01, tau=0.02)
            tips = {}
            for solver in ("multiple_shooting", "shooting", "collocation", "collocation_trapezoidal"):
                ch = PneumaticChambers("c", span, [[0.005, 0]], 2e-5, pressure_range=(0, 1e6))
                try:
                    arm = SimulatedArm(rod, [ch], sensors=[TipPoses(at=[L])], dt=5e-4, solver=solver)
                except ValueError:
                    continue  # not a solver of this build
                try:
                    res = softarm.run(arm, lambda t, y, r: {"c": [1e5]}, None, duration=0.05,
                                      rate_hz=1000)
                except RuntimeError:  # ConvergenceError
                    continue
                tips[solver] = res.final_measurement["tip_pose"][0, :3]
            for solver, tip in tips.items():
                if solver != "multiple_shooting":
                    rows.append({"bench": "actuator_span_end_solvers", "span": span_name, "N": N,
                                 "solver": solver, "tip_x_m": float(tips["multiple_shooting"][0]),
                                 "tip_difference_to_multiple_shooting_m":
                                     float(np.linalg.norm(tip - tips["multiple_shooting"]))})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=7)
    ap.add_argument("--steps", type=int, default=300)
    a = ap.parse_args()
    print(json.dumps(cost(a.blocks, a.steps) + convergence() + span_end_solvers(), indent=1))


if __name__ == "__main__":
    main()
