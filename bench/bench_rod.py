"""Microbenchmark of the Cosserat time step: median microseconds per step, as JSON records.

Cases: the steel cantilever of shared/DESIGN.md 3.1 (E 200 GPa, r 1 mm, L 0.5 m, rho 8000,
dt 2 ms) at N = 40, 100, 200, read two ways: a 20 g tip mass attached and released under gravity
from the straight rod, and the rod bent by a 20 g tip weight that is released (removed) at
t = 0; and the hydrogel arm of Table 3.1 (N 80, dt 0.1 s) in water. Each step is timed separately (GIL released in C++);
the median is reported with p90 and mean (the first few hundred steps, while the released rod
still rings in many modes, need more Newton iterations), the mean Newton iterations, scalar
integrations and lane passes (4 guesses integrated side by side) per step.

Soft arm (issue 10, case "soft_arm"): the arm of softarm.validation.soft_arm (L 0.2 m, r 1 cm,
rho 1100, E 11.5 kPa: gravity number 300), clamped horizontally and released under gravity,
undamped and with a damping time of 0.01 s, N = 100 at dt = 5 ms (and N = 40, 200) with BDF2;
N = 100 at dt = 1 ms, and at 5 ms with the trapezoidal rule (alpha -0.5); solver="auto" (what it
picked is in the record). Steps are timed after the first 0.25 s
of the fall (50 steps), over the next `--soft-steps` steps.

    python bench/bench_rod.py [--steps 2000] [--soft-steps 300] [--only steel|soft]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
from softarm import presets
from softarm.simulator import Simulator


def machine() -> dict:
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "load_avg_1min": os.getloadavg()[0]}


def time_steps(sim: Simulator, steps: int, warmup: int = 50) -> dict:
    for _ in range(warmup):
        sim.step()
    core = sim.native
    ts = np.empty(steps)
    evals = passes = iters = 0
    for i in range(steps):
        t0 = time.perf_counter_ns()
        core.step()
        ts[i] = time.perf_counter_ns() - t0
        rep = core.last_report
        evals += rep["residual_evals"]
        passes += rep["lane_passes"]
        iters += rep["iterations"]
    return {"us_per_step": float(np.median(ts) / 1e3), "us_per_step_p90": float(np.percentile(ts, 90) / 1e3),
            "us_per_step_mean": float(np.mean(ts) / 1e3), "newton_iterations_per_step": iters / steps,
            "integrations_per_step": evals / steps, "lane_passes_per_step": passes / steps}


def soft_arm_records(steps: int) -> list[dict]:
    from softarm.validation import soft_arm
    records = []
    # BDF2 (alpha 0) at the dt of 5 ms; then dt 1 ms and the trapezoidal rule at 5 ms,
    # where auto goes over all nodes with the staggered scheme.
    for N, dt, alpha in ((100, 5e-3, 0.0), (40, 5e-3, 0.0), (200, 5e-3, 0.0), (100, 1e-3, 0.0),
                         (100, 5e-3, -0.5)):
        for tau in (0.0, 0.01):
            sim = Simulator(soft_arm(N, 300.0, tau=tau), dt=dt, alpha=alpha, gravity=(0.0, 0.0, -9.81))
            rec = {"case": "soft_arm", "N": N, "dt": dt, "alpha": alpha, "damping_time_s": tau,
                   "gravity_number": 300.0}
            rec.update(time_steps(sim, steps))
            rep = sim.last_report
            rec.update({"solver": rep["solver"], "segments": rep["segments"],
                        "arc_length_scheme": rep.get("arc_length_scheme", "rk4"),
                        "sensitivity_exponent": rep["sensitivity_exponent"]})
            records.append(rec)
    return records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--soft-steps", type=int, default=300)
    ap.add_argument("--only", choices=("steel", "soft"), default=None)
    args = ap.parse_args()
    records = []
    if args.only != "soft":
        records += steel_records(args.steps)
    if args.only != "steel":
        records += soft_arm_records(args.soft_steps)
    m = machine()
    for r in records:
        r.update(m)
    print(json.dumps(records, indent=1))


def steel_records(steps: int) -> list[dict]:
    records = []
    for N in (40, 100, 200):
        sim = Simulator(presets.steel_cantilever(N=N), dt=2e-3, gravity=(-9.81, 0.0, 0.0),
                        tip_mass=0.02)
        rec = {"case": "steel_cantilever_tip_mass", "N": N, "dt": 2e-3}
        rec.update(time_steps(sim, steps))
        records.append(rec)
        sim = Simulator(presets.steel_cantilever(N=N), dt=2e-3, gravity=(-9.81, 0.0, 0.0))
        sim.tip_force = (-0.02 * 9.81, 0.0, 0.0)
        sim.solve_static()
        sim.tip_force = (0.0, 0.0, 0.0)
        rec = {"case": "steel_cantilever_weight_released", "N": N, "dt": 2e-3}
        rec.update(time_steps(sim, steps, warmup=0))
        records.append(rec)
    rod = presets.hydrogel_arm(N=80).with_(base_rotation=presets.horizontal_base())
    sim = Simulator(rod, dt=0.1, gravity=(0.0, 0.0, -9.81), fluid_density=presets.WATER_DENSITY,
                    drag=presets.hydrogel_drag_coefficient())
    rec = {"case": "hydrogel_arm_table_3_1", "N": 80, "dt": 0.1}
    rec.update(time_steps(sim, min(steps, 1000)))
    records.append(rec)
    return records


if __name__ == "__main__":
    main()
