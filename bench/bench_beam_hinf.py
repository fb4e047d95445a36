"""Benchmark: Algorithms 1-3 and the quasi-Newton method on the Table 2.1 beam.

Prints one JSON record per run to stdout (a list): algorithm, N, wall_time_s,
init_wall_time_s, peak_rss_mb (process high-water mark after the run), gamma_certified,
iterations. Progress goes to stderr. Usage:

    PYTHONPATH=python .venv/bin/python bench/bench_beam_hinf.py [--N 40] [--decay-rate 0.8]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--N", type=int, nargs="+", default=[40])
    ap.add_argument("--decay-rate", type=float, default=0.8)
    ap.add_argument("--max-iter", type=int, default=20)
    ap.add_argument("--qn-time", type=float, default=60.0)
    a = ap.parse_args(argv)

    from softarm.synthesis._blas import limit_blas_threads

    limit_blas_threads(1)
    from softarm.beam.regulator import beam_plant
    from softarm.synthesis.bmi import algorithm1, algorithm2, algorithm3, initialize
    from softarm.synthesis.plant import tridiagonal_mask
    from softarm.synthesis.quasi_newton import quasi_newton

    records = []
    for N in a.N:
        plant = beam_plant(N=N)
        mask = tridiagonal_mask(N)
        rpr = 1 if N <= 10 else N
        for decay in (0.0, a.decay_rate):
            t0 = time.perf_counter()
            init = initialize(plant, mask, decay_rate=decay, rows_per_round=rpr)
            t_init = time.perf_counter() - t0
            runs = [("algorithm_1", algorithm1, {"init": init, "max_iter": a.max_iter}),
                    ("algorithm_2", algorithm2, {"init": init, "max_iter": a.max_iter}),
                    ("algorithm_3", algorithm3, {"init": init, "max_iter": a.max_iter})]
            if decay > 0:
                runs.append(("quasi_newton", quasi_newton,
                             {"K0": init.K, "decay_rate": decay, "restarts": 4,
                              "time_limit_s": a.qn_time}))
            for name, fn, kw in runs:
                print(f"[bench] N={N} decay={decay} {name}", file=sys.stderr, flush=True)
                t0 = time.perf_counter()
                res = fn(plant, mask, **kw)
                wall = time.perf_counter() - t0
                records.append({
                    "algorithm": name, "n_segments": N, "decay_rate_constraint_per_s": decay,
                    "wall_time_s": round(wall, 3), "init_wall_time_s": round(t_init, 3),
                    "total_wall_time_s": round(wall + t_init, 3),
                    "peak_rss_mb": round(_peak_rss_mb(), 1),
                    "gamma_certified": res.gamma_certified, "iterations": res.iterations,
                })
                print(json.dumps(records[-1]), file=sys.stderr, flush=True)
    print(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
