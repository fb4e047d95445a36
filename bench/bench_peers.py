"""softarm against PyElastica (explicit position Verlet) on the same soft arm, as JSON records.

The arm of softarm.validation.soft_arm: L 0.2 m, r 1 cm, rho 1100 kg/m^3, E 11.5 kPa (gravity
number 300), G = E / 3 in both codes (Poisson 0.5; PyElastica's default), shear coefficient 4/3
in both, clamped horizontally (along +x) and released from straight under gravity (-z),
undamped, for `--duration` seconds. Both codes are timed on the same N (elements / intervals).

- softarm: solver="auto" at dt = `--dt` (control rate, default 5 ms), BDF2.
- PyElastica: at its largest stable dt, found by halving from 1 ms until a run of the whole
  duration stays finite and the rod stays shorter than 3 L.
- Reference: softarm at N = `--ref-N` and dt = `--ref-dt` (converged: see the record's
  reference_self_check_m, the difference to a run at twice the dt).
- Tip error: max over the sampling times of |tip - tip_ref| / L. They are every 20 ms, the
  largest candidate step, so that every run (each dt divides it) is compared at the same times.
- Speed: simulated seconds per wall second, median of `--repeats` interleaved runs.
- Equal accuracy (second record): the tip error of PyElastica at `--N` is the target; each code
  then runs its fastest discretization whose tip error is at most that target (softarm: N from
  `--softarm-Ns` at dt from `--softarm-dts`; PyElastica: N from `--pyelastica-Ns`, each at its
  largest stable dt), timed as above.

    python bench/bench_peers.py [--N 100] [--duration 0.3] [--repeats 3]

Needs the optional extra: pip install ".[peers]" (pyelastica).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from softarm.simulator import Simulator
from softarm.validation import SOFT_ARM_DENSITY, SOFT_ARM_LENGTH, SOFT_ARM_RADIUS, soft_arm

GRAVITY_NUMBER = 300.0
SAMPLE_DT = 0.02  # [s] tip sampling for the error: a multiple of every dt run here


def sample_every(dt: float) -> int:
    """Steps of dt [s] per sampling interval; SystemExit unless dt divides SAMPLE_DT."""
    k = int(round(SAMPLE_DT / dt))
    if k < 1 or abs(k * dt - SAMPLE_DT) > 1e-9 * SAMPLE_DT:
        raise SystemExit(f"dt = {dt} s does not divide the tip sampling interval {SAMPLE_DT} s: "
                         "every run is compared at the same times, so dt must be SAMPLE_DT / k")
    return k


def softarm_tip_history(N: int, dt: float, duration: float) -> tuple[np.ndarray, float]:
    """Tip positions at the sampling times (T, 3) and the wall time of the stepping [s]."""
    sim = Simulator(soft_arm(N, GRAVITY_NUMBER), dt=dt, gravity=(0.0, 0.0, -9.81))
    every = sample_every(dt)
    n = int(round(duration / dt))
    out = [sim.tip_position.copy()]
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        sim.step()
        if i % every == 0:
            out.append(sim.tip_position.copy())
    return np.array(out), time.perf_counter() - t0


def pyelastica_tip_history(N: int, dt: float, duration: float) -> tuple[np.ndarray | None, float]:
    """The same with PyElastica; None if the run blew up (not finite, or longer than 3 L)."""
    import elastica as ea

    class Arm(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
        pass

    E = soft_arm(N, GRAVITY_NUMBER).E
    arm = Arm()
    rod = ea.CosseratRod.straight_rod(N, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                                      SOFT_ARM_LENGTH, SOFT_ARM_RADIUS, SOFT_ARM_DENSITY,
                                      youngs_modulus=E, shear_modulus=E / 3)
    arm.append(rod)
    arm.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,))
    arm.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.array([0.0, 0.0, -9.81]))
    arm.finalize()
    stepper = ea.PositionVerlet()
    every = sample_every(dt)
    n = int(round(duration / dt))
    out = [rod.position_collection[:, -1].copy()]
    t, t0 = 0.0, time.perf_counter()
    for i in range(1, n + 1):
        t = stepper.step(arm, t, dt)
        if i % every == 0:
            tip = rod.position_collection[:, -1].copy()
            if not np.all(np.isfinite(tip)) or np.linalg.norm(tip) > 3 * SOFT_ARM_LENGTH:
                return None, time.perf_counter() - t0
            out.append(tip)
    return np.array(out), time.perf_counter() - t0


def tip_error(a: np.ndarray, ref: np.ndarray) -> float:
    """max_t |a(t) - ref(t)| / L over the common sampling times (both every SAMPLE_DT)."""
    k = min(len(a), len(ref))
    return float(np.max(np.linalg.norm(a[:k] - ref[:k], axis=1)) / SOFT_ARM_LENGTH)


def largest_stable_dt(N: int, duration: float) -> tuple[float, np.ndarray]:
    """PyElastica's largest stable dt (halving from 1 ms; dt divides the sampling step) and its tips."""
    for k in range(8):
        dt = 1e-3 / 2**k
        tips, _ = pyelastica_tip_history(N, dt, duration)
        if tips is not None:
            return dt, tips
    raise SystemExit(f"PyElastica did not run stably at any dt tried (N = {N})")


def fastest_within(runs: list[dict], target: float) -> dict | None:
    """The run with the most simulated seconds per wall second whose tip error <= target."""
    ok = [r for r in runs if r["tip_error"] <= target]
    return max(ok, key=lambda r: r["rate"]) if ok else None


def equal_accuracy_record(args, ref: np.ndarray, target: float) -> dict:
    """Both codes at their fastest discretization within PyElastica's tip error at args.N."""
    ours = []
    for N in args.softarm_Ns:
        for dt in args.softarm_dts:
            try:
                tips, wall = softarm_tip_history(N, dt, args.duration)
            except RuntimeError:  # a discretization that does not converge is not a candidate
                continue
            ours.append({"N": N, "dt": dt, "rate": args.duration / wall, "tip_error": tip_error(tips, ref)})
    theirs = []
    for N in args.pyelastica_Ns:
        dt, tips = largest_stable_dt(N, args.duration)
        theirs.append({"N": N, "dt": dt, "tip_error": tip_error(tips, ref)})
    a = fastest_within(ours, target)
    for r in theirs:  # time every PyElastica candidate (no cheap first run to rank them by)
        r["rate"] = np.median([args.duration / pyelastica_tip_history(r["N"], r["dt"], args.duration)[1]
                               for _ in range(args.repeats)])
    b = fastest_within(theirs, target)
    rec = {"case": "soft_arm_released_under_gravity_equal_accuracy", "duration_s": args.duration,
           "target_tip_error": target, "softarm_candidates": len(ours), "pyelastica_candidates": len(theirs)}
    if a is None or b is None:
        rec["note"] = "no candidate within the target: " + ("softarm" if a is None else "pyelastica")
        return rec
    rates = []
    for _ in range(args.repeats):  # interleaved with PyElastica's chosen run
        rates.append(args.duration / softarm_tip_history(a["N"], a["dt"], args.duration)[1])
        pyelastica_tip_history(b["N"], b["dt"], args.duration)
    rec.update({"softarm_N": a["N"], "softarm_dt": a["dt"], "softarm_sim_s_per_wall_s": float(np.median(rates)),
                "softarm_tip_error": a["tip_error"], "pyelastica_N": b["N"], "pyelastica_dt": b["dt"],
                "pyelastica_sim_s_per_wall_s": float(b["rate"]), "pyelastica_tip_error": b["tip_error"],
                "ratio_vs_pyelastica": float(np.median(rates) / b["rate"]), "repeats": args.repeats,
                "load_avg_1min": os.getloadavg()[0]})
    return rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--N", type=int, default=100)
    ap.add_argument("--dt", type=float, default=5e-3, help="softarm's step [s]")
    ap.add_argument("--duration", type=float, default=0.3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ref-N", type=int, default=200)
    ap.add_argument("--ref-dt", type=float, default=5e-4)
    ap.add_argument("--softarm-Ns", type=int, nargs="+", default=[10, 12, 13, 14, 15, 20, 40, 100])
    ap.add_argument("--softarm-dts", type=float, nargs="+", default=[5e-3, 1e-2, 2e-2])
    ap.add_argument("--pyelastica-Ns", type=int, nargs="+", default=[10, 20, 40, 50, 60, 80, 100])
    args = ap.parse_args()
    for dt in [args.dt, args.ref_dt, 2 * args.ref_dt, *args.softarm_dts]:
        sample_every(dt)  # before any run: a dt that the sampling cannot compare ends here

    ref, _ = softarm_tip_history(args.ref_N, args.ref_dt, args.duration)
    ref2, _ = softarm_tip_history(args.ref_N, 2 * args.ref_dt, args.duration)
    self_check = tip_error(ref2, ref) * SOFT_ARM_LENGTH

    pyelastica_tip_history(args.N, 1e-4, 0.01)  # numba compilation outside the timings
    pe_dt, _ = largest_stable_dt(args.N, args.duration)

    ours, theirs = [], []
    for _ in range(args.repeats):  # interleaved
        tips, wall = softarm_tip_history(args.N, args.dt, args.duration)
        ours.append((args.duration / wall, tip_error(tips, ref)))
        tips, wall = pyelastica_tip_history(args.N, pe_dt, args.duration)
        theirs.append((args.duration / wall, tip_error(tips, ref) if tips is not None else float("inf")))
    s_rate, s_err = np.median([o[0] for o in ours]), ours[0][1]
    p_rate, p_err = np.median([o[0] for o in theirs]), theirs[0][1]
    rec = {"case": "soft_arm_released_under_gravity", "N": args.N, "duration_s": args.duration,
           "gravity_number": GRAVITY_NUMBER, "softarm_dt": args.dt, "pyelastica_dt": pe_dt,
           "softarm_sim_s_per_wall_s": float(s_rate), "pyelastica_sim_s_per_wall_s": float(p_rate),
           "ratio_vs_pyelastica": float(s_rate / p_rate),
           "softarm_tip_error": s_err, "pyelastica_tip_error": p_err,
           "reference_N": args.ref_N, "reference_dt": args.ref_dt,
           "reference_self_check_m": self_check, "repeats": args.repeats,
           "load_avg_1min": os.getloadavg()[0], "cores": os.cpu_count()}
    print(json.dumps([rec, equal_accuracy_record(args, ref, p_err)], indent=1))


if __name__ == "__main__":
    main()
