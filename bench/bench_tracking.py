"""Benchmark: closed-loop (tracking controller inside the arc-length integration) vs open-loop
step of the tapered hydrogel arm in water, N = 80, dt = 0.1 s (Table 3.1).

Prints a JSON list of flat records: case, N, dt_s, us_per_step, us_per_integration,
integrations_per_step, overhead_ratio (closed-loop time / open-loop time, per step and per
arc-length integration). Target: the controller adds less than 30 % to a step.

    PYTHONPATH=python python bench/bench_tracking.py [--steps 600] [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from softarm import presets
from softarm.control import TrackingController, references
from softarm.simulator import Simulator


def _sim(N: int, dt: float) -> Simulator:
    rod = presets.hydrogel_arm(tapered=True, N=N)
    return Simulator(rod, dt=dt, gravity=(0.0, 0.0, -9.81), fluid_density=presets.WATER_DENSITY,
                     drag=presets.hydrogel_drag_coefficient())


def _time_core_advance(sim: Simulator, steps: int) -> tuple[float, int]:
    t0 = time.perf_counter()
    evals = sim.native.advance(steps)
    return time.perf_counter() - t0, int(evals)


def bench(N: int = 80, dt: float = 0.1, steps: int = 600, repeats: int = 7) -> list[dict]:
    """Best-of-``repeats`` timings of ``steps`` steps for each case; returns the records."""
    out = []

    def record(case, wall, evals, extra=None):
        rec = {"case": case, "N": N, "dt_s": dt, "steps": steps,
               "us_per_step": 1e6 * wall / steps, "us_per_integration": 1e6 * wall / max(evals, 1),
               "integrations_per_step": evals / steps}
        rec.update(extra or {})
        out.append(rec)
        return rec

    # Open loop: the arm released in water (gravity, buoyancy, drag), stepped in C++.
    best = None
    for _ in range(repeats):
        sim = _sim(N, dt)
        wall, evals = _time_core_advance(sim, steps)
        best = (wall, evals) if best is None or wall < best[0] else best
    open_rec = record("open_loop", *best)

    # Closed loop, static bending reference set once: the C++ cost of the controller term.
    best = None
    for _ in range(repeats):
        sim = _sim(N, dt)
        rod = sim.rod
        u = np.outer(rod.s / rod.length, [15.0, -20.0, 0.0])
        ctl = TrackingController(sim, references.constant(rod.s, u=u))
        ctl.start()
        ctl.step()
        wall, evals = _time_core_advance(sim, steps)
        best = (wall, evals) if best is None or wall < best[0] else best
    record("closed_loop_static_reference", *best)

    # Closed loop, time-varying bending reference (3.23)-(3.24) generated and set every step
    # from Python: what a user of TrackingController.step pays.
    best = None
    for _ in range(repeats):
        sim = _sim(N, dt)
        ctl = TrackingController(sim, references.bending(sim.rod.s, sim.rod.length))
        ctl.start()
        evals = 0
        t0 = time.perf_counter()
        for _ in range(steps):
            ctl.step()
            evals += sim.last_report["residual_evals"]
        wall = time.perf_counter() - t0
        best = (wall, evals) if best is None or wall < best[0] else best
    record("closed_loop_bending_python_reference", *best)

    # The same motion open loop: the actuator loads recorded from a closed-loop bending run,
    # replayed as distributed loads and tip wrench (set from Python every step, like the
    # reference above), so both sides do the same work per step outside the solver.
    sim = _sim(N, dt)
    ctl = TrackingController(sim, references.bending(sim.rod.s, sim.rod.length))
    ctl.start()
    res = ctl.run(steps * dt)
    best = None
    for _ in range(repeats):
        sim = _sim(N, dt)
        sim.native.reset(0.0)
        evals = 0
        t0 = time.perf_counter()
        for i in range(1, steps + 1):
            sim.set_distributed_load(res.f_a[i], res.l_a[i])
            sim.tip_force = res.tip_force[i]
            sim.tip_moment = res.tip_moment[i]
            sim.step()
            evals += sim.last_report["residual_evals"]
        wall = time.perf_counter() - t0
        best = (wall, evals) if best is None or wall < best[0] else best
    replay = record("open_loop_replay_of_bending_loads", *best)
    closed = out[2]
    closed["overhead_ratio_vs_replay"] = closed["us_per_step"] / replay["us_per_step"]

    for rec in out:
        rec["overhead_ratio"] = rec["us_per_step"] / open_rec["us_per_step"]
        rec["overhead_ratio_per_integration"] = rec["us_per_integration"] / open_rec["us_per_integration"]
        rec["target_overhead_ratio"] = 1.3
    out.append(interleaved(N, dt, rounds=20 * repeats))
    return out


def interleaved(N: int, dt: float, rounds: int = 140, block: int = 10) -> dict:
    """Open loop and closed loop (static reference) stepped in alternating blocks of ``block``
    steps; the ratio of the median block times is robust to the machine's slow drifts."""
    open_sim = _sim(N, dt)
    closed_sim = _sim(N, dt)
    rod = closed_sim.rod
    ctl = TrackingController(closed_sim, references.constant(rod.s, u=np.outer(
        rod.s / rod.length, [15.0, -20.0, 0.0])))
    ctl.start()
    ctl.step()
    t_open, t_closed = [], []
    for _ in range(rounds):
        t_open.append(_time_core_advance(open_sim, block)[0])
        t_closed.append(_time_core_advance(closed_sim, block)[0])
    mo, mc = float(np.median(t_open)), float(np.median(t_closed))
    return {"case": "controller_overhead_interleaved", "N": N, "dt_s": dt,
            "steps": rounds * block, "open_us_per_step_median": 1e6 * mo / block,
            "us_per_step": 1e6 * mc / block, "overhead_ratio": mc / mo,
            "target_overhead_ratio": 1.3}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--N", type=int, default=80)
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--steps", type=int, default=600, help="steps per case (<= 1200 for the replay)")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    print(json.dumps(bench(args.N, args.dt, args.steps, args.repeats), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
