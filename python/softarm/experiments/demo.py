"""``softarm demo``: the tapered hydrogel arm (Table 3.1) released in water.

The arm leaves its base horizontally and sinks under gravity and buoyancy ((rho - rho_w) A g
of (3.22)) against its stiffness and the square-law drag of the water. Writes snapshots with 8
rings (the virtual segments of Fig. 3.2) and the tip trajectory to the output folder.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from softarm import presets
from softarm.plotting import plt, snapshots
from softarm.simulator import Simulator


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="softarm demo", description=__doc__)
    ap.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--dt", type=float, default=0.1, help="time step [s] (Table 3.1: 0.1)")
    ap.add_argument("--N", type=int, default=80, help="intervals (Table 3.1: 80)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    rod = presets.hydrogel_arm(tapered=True, N=args.N).with_(base_rotation=presets.horizontal_base())
    sim = Simulator(rod, dt=args.dt, gravity=(0.0, 0.0, -9.81),
                    fluid_density=presets.WATER_DENSITY, drag=presets.hydrogel_drag_coefficient())
    t0 = time.perf_counter()
    traj = sim.run(duration=args.duration, record=("p", "R"), progress=not args.no_progress)
    wall = time.perf_counter() - t0

    idx = np.unique(np.linspace(0, len(traj.t) - 1, 4).round().astype(int))
    snapshots(out / "snapshots.png", traj.t[idx], traj["p"][idx], traj["R"][idx],
              np.asarray(rod.radius), rings=8,
              title="Tapered hydrogel arm released in water (Table 3.1)")
    tip = traj.tip_position * 1e3
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.5))
    axs[0].plot(traj.t, tip[:, 2])
    axs[0].set_xlabel("t [s]")
    axs[0].set_ylabel("tip height z [mm]")
    for i in idx:  # side view of the backbone; the vertical axis is stretched to show the sag
        axs[1].plot(traj["p"][i, :, 0] * 1e3, traj["p"][i, :, 2] * 1e3, label=f"t = {traj.t[i]:.3g} s")
    axs[1].set_xlabel("x [mm]")
    axs[1].set_ylabel("z [mm] (stretched)")
    axs[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "tip_trajectory.png", dpi=120)
    plt.close(fig)

    summary = {"case": "hydrogel_arm_in_water", "N": args.N, "dt_s": args.dt,
               "duration_s": args.duration, "steps": len(traj.t) - 1, "wall_time_s": wall,
               "us_per_step": 1e6 * wall / max(len(traj.t) - 1, 1),
               "final_tip_x_mm": float(tip[-1, 0]), "final_tip_z_mm": float(tip[-1, 2]),
               "figures": [str(out / "snapshots.png"), str(out / "tip_trajectory.png")]}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary, indent=1))
    return 0
