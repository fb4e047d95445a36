"""The inverse-dynamics tracking law on a truly soft arm at control-rate steps.

    python examples/tracking_soft_arm.py                       # solver="auto"
    python examples/tracking_soft_arm.py --solver multiple_shooting --duration 1.0
    python examples/tracking_soft_arm.py --N 60 --dt 1e-3 5e-3 --alpha 0 --failed-node 30

The arm of issue 10 (softarm.validation.soft_arm: L 0.2 m, r 1 cm, E 11.5 kPa, clamped
horizontally under gravity) tracks the bending reference (3.23)-(3.24) from rest at it, for N
20, 40, 100; dt 0.5, 1, 5 ms; BDF2 and the trapezoidal rule (or those given). Prints one JSON record per run:
the largest |u - u_ref| [1/m] in each quarter of the run, or where a step failed, and what the
solver used. The table of docs/cosserat_tracking.md ("Soft arms at control-rate steps").
"""

from __future__ import annotations

import argparse
import itertools
import json

import numpy as np
from softarm.control import TrackingController, references
from softarm.simulator import ConvergenceError, Simulator
from softarm.validation import soft_arm


def run(N: int, dt: float, alpha: float, solver: str, duration: float, failed_node: int | None = None) -> dict:
    rod = soft_arm(N, 300.0)
    sim = Simulator(rod, dt=dt, alpha=alpha, gravity=(0, 0, -9.81), solver=solver)
    ctl = TrackingController(sim, references.bending(rod.s, rod.length))
    rec = {"N": N, "dt": dt, "alpha": alpha, "solver": solver, "duration_s": duration,
           "failed_node": failed_node}
    quarters = []
    try:
        ctl.start()
        if failed_node is not None:
            ctl.set_failed_nodes([failed_node])
        for _ in range(4):
            res = ctl.run(duration=duration / 4)
            quarters.append(float(np.abs(res.u - res.u_ref).max()))
        rep = sim.last_report
        rec.update({"converged": True, "used": rep["solver"], "segments": rep["segments"],
                    "arc_length_scheme": rep.get("arc_length_scheme", "rk4")})
    except ConvergenceError as e:
        rec.update({"converged": False, "failed_at_s": e.t})
    rec["max_abs_u_error_per_quarter"] = quarters
    return rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--solver", default="auto")
    ap.add_argument("--duration", type=float, default=1.0, help="[s] per run")
    ap.add_argument("--N", type=int, nargs="+", default=[20, 40, 100])
    ap.add_argument("--dt", type=float, nargs="+", default=[5e-4, 1e-3, 5e-3], help="[s]")
    ap.add_argument("--alpha", type=float, nargs="+", default=[0.0, -0.5])
    ap.add_argument("--failed-node", type=int, default=None, help="a node without actuation")
    args = ap.parse_args()
    for N, dt, alpha in itertools.product(args.N, args.dt, args.alpha):
        print(json.dumps(run(N, dt, alpha, args.solver, args.duration, args.failed_node)), flush=True)


if __name__ == "__main__":
    main()
