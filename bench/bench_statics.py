"""The numbers of docs/cosserat.md "Statics" and "Resolution", as JSON records (one per line).

- ``hanging_soft_arm``: the default ``solve_static()`` on the soft arm of issue 10 (L 0.2 m,
  r 1 cm, rho 1000, horizontal clamp) for E = 5, 10, 20, 40 kPa at N = 40: continuation steps,
  Newton iterations, median wall time of 3 runs, stability eigenvalue, tip, and the distance to
  the energy-descent minimum (softarm/energy_descent.py); and the single full-load step.
- ``column``: the slender column (r/L = 0.005, N = 40) at 1.5, 3 and 5 x the Euler load: tip
  against the elliptic-integral elastica, stability, steps; and the Euler load of the check.
- ``resolution``: the hanging arm's tip error against N = 160 for N = 6 ... 40 with k ds.
- ``min_intervals``: the elastica at alpha = 10, tip error / L for N = 4 ... 8 (Rod.N >= 4).

    python bench/bench_statics.py
"""

from __future__ import annotations

import json
import time
import warnings

import numpy as np
from softarm import statics, validation
from softarm.energy_descent import minimize_energy
from softarm.rod import Rod
from softarm.simulator import Simulator

G = (0.0, 0.0, -9.81)


def emit(**rec) -> None:
    print(json.dumps({k: (float(v) if isinstance(v, (np.floating,)) else v) for k, v in rec.items()}),
          flush=True)


def hanging() -> None:
    for E in (5e3, 1e4, 2e4, 4e4):
        times = []
        for _ in range(3):
            sim = Simulator(validation.hanging_soft_arm(40, E=E), dt=1e-3, gravity=G)
            t0 = time.perf_counter()
            res = sim.solve_static()
            times.append(time.perf_counter() - t0)
        p, _, _ = minimize_energy(sim)
        one = Simulator(validation.hanging_soft_arm(40, E=E), dt=1e-3, gravity=G)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r1 = one.solve_static(1, follow_unstable=False)
            single = {"single_step_tip_x_m": float(one.tip_position[0]),
                      "single_step_tip_z_m": float(one.tip_position[2]),
                      "single_step_stable": r1.stable, "single_step_min_clearance": r1.min_clearance}
        except Exception as exc:  # noqa: BLE001 - recorded, not hidden
            single = {"single_step_error": type(exc).__name__}
        emit(case="hanging_soft_arm", N=40, E_Pa=E, load_steps=res.load_steps,
             rejected_steps=res.rejected_steps, newton_iterations=res.iterations,
             seconds_median=float(np.median(times)), stable=res.stable,
             eigenvalue_per_s2=res.eigenvalue, min_clearance=res.min_clearance,
             tip_x_m=float(sim.tip_position[0]), tip_z_m=float(sim.tip_position[2]),
             energy_descent_distance_over_L=float(np.linalg.norm(p[-1] - sim.tip_position) / 0.2),
             **single)


def column() -> None:
    rod, EI, pcr = validation.column(40)
    emit(case="euler_buckling", N=40, load_over_euler=validation.buckling_load(40) / pcr)
    for f in (1.5, 3.0, 5.0):
        sim = Simulator(rod, dt=1e-3)
        sim.tip_force = (0.0, 0.0, -f * pcr)
        t0 = time.perf_counter()
        res = sim.solve_static()
        dt = time.perf_counter() - t0
        lat, ax = validation.elastica_column_tip(f * pcr, EI, rod.length)
        tip = sim.tip_position
        emit(case="column", N=40, load_over_euler=f, stable=res.stable,
             followed_unstable_mode=res.followed_unstable_mode, load_steps=res.load_steps,
             rejected_steps=res.rejected_steps, seconds=dt,
             lateral_rel_error=abs(np.hypot(tip[0], tip[1]) - lat) / lat,
             axial_rel_error=abs(tip[2] - ax) / abs(ax))


def resolution() -> None:
    statics.RESOLUTION_ERROR = np.inf  # measure, do not refuse
    ref = None
    for N in (160, 6, 8, 10, 12, 16, 20, 24, 30, 40):
        sim = Simulator(validation.hanging_soft_arm(N), dt=1e-3, gravity=G)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sim.solve_static(check_stability=False)
        if ref is None:
            ref = sim.tip_position
            continue
        kds, _ = statics.resolution(sim)
        emit(case="resolution", N=N, k_ds=kds,
             tip_error_over_L=float(np.linalg.norm(sim.tip_position - ref) / 0.2))


def min_intervals() -> None:
    """N = 2 and 3 are refused now; their numbers in the docs come from commit ad34f1e."""
    EI = 1e7 * np.pi * 0.005**4 / 4

    def tip(N):
        sim = Simulator(Rod(length=1.0, N=N, radius=0.005, E=1e7, density=1000.0), dt=1e-3)
        sim.tip_force = (10 * EI, 0.0, 0.0)
        sim.solve_static(check_stability=False)
        return sim.tip_position

    ref = tip(160)
    for N in (4, 5, 6, 8):
        emit(case="min_intervals", N=N, elastica_alpha=10.0,
             tip_error_over_L=float(np.linalg.norm(tip(N) - ref)))


if __name__ == "__main__":
    hanging()
    column()
    resolution()
    min_intervals()
