"""Close a loop through the rig's real protocols: a controller, RigArm, and the twin (or a rig).

    python examples/closed_loop_twin.py                     # twin in this process, virtual clock
    python examples/closed_loop_twin.py --clock real        # ... against the wall clock
    softarm twin                                            # or: a twin in another process,
    python examples/closed_loop_twin.py --board /dev/pts/N --mocap 127.0.0.1:PORT
                                                            # (the same flags reach a real rig)

The controller (feed-forward through the chambers' inverse wrench map plus PI on the measured
tip deflection) only sees RigArm: NatNet frames in, SET_OUTPUTS out. Prints one JSON record
(nrmse_percent of the tip deflection, cycles, deadline misses, faults) and writes a figure of
the reference, the measured tip and the regulators' pressures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import softarm
from softarm.hardware.faults import Fault
from softarm.hardware.runtime.rig_arm import RigArm
from softarm.hardware.runtime.rig_config import load_rig
from softarm.hardware.sim import twin_check as tc
from softarm.hardware.sim.twin import Twin
from softarm.metrics import nrmse_percent

RIG = Path(__file__).resolve().parent / "rigs" / "twin_two_segment.toml"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rig", default=str(RIG), help="rig file")
    ap.add_argument("--board", default=None, help="board serial port (default: start a twin)")
    ap.add_argument("--mocap", default=None, help="Motive host:port (default: start a twin)")
    ap.add_argument("--clock", choices=["virtual", "real"], default="virtual",
                    help="clock of the in-process twin")
    ap.add_argument("--duration", type=float, default=6.0, help="length of the run (s)")
    ap.add_argument("--figure", default="out/closed_loop_twin.png", help="figure path")
    args = ap.parse_args(argv)

    rig = load_rig(args.rig)
    acts = tc.default_actuators()
    twin = None
    if args.board is None and args.mocap is None:
        twin = Twin(tc.default_arm(), rig, clock=args.clock).start()
        rig = twin.rig_config()
    else:
        rig = rig.with_addresses(board=args.board, mocap=args.mocap)
    faults = []
    try:
        with RigArm(rig, acts) as plant:
            res = softarm.run(plant, tc.TipBendingController(acts), tc.PreviewReference(),
                              duration=args.duration, rate_hz=rig.rate_hz, progress=True)
    except Fault as e:
        print(f"fault: {e.kind}: {e} (outputs switched off)", file=sys.stderr)
        faults.append(e.kind)
        res = None
    finally:
        if twin is not None:
            twin.stop()
    if res is None:
        print(json.dumps([{"faults": faults}]))
        return 3
    x = res.measurements["tip_pose"][:, -1, 0]
    ref = res.references["x_m"].reshape(-1)
    skip = len(x) // 4   # the PI starts from rest
    rec = {"nrmse_percent": nrmse_percent(x[skip:], ref[skip:]), "cycles": res.meta["cycles"],
           "deadline_misses": res.meta["deadline_misses"], "faults": faults,
           "wall_time_s": res.meta["wall_time_s"], "clock": args.clock if twin else "devices"}
    print(json.dumps([rec]))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    a1.plot(res.t, 1e3 * ref, "k--", label="reference")
    a1.plot(res.t, 1e3 * x, label="measured tip (NatNet)")
    a1.set_ylabel("tip deflection x [mm]")
    a1.legend()
    a2.plot(res.t, 1e-3 * res.commands["seg0"], lw=0.8)
    a2.plot(res.t, 1e-3 * res.measurements["seg0.input"], ":", lw=1.2)
    a2.set_ylabel("seg0 chambers [kPa]\n(solid: set-point, dotted: read-back)")
    a2.set_xlabel("t [s]")
    fig.suptitle(f"closed loop through the twin: NRMSE {rec['nrmse_percent']:.2f} %")
    fig.tight_layout()
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure, dpi=120)
    print(f"figure: {args.figure}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
