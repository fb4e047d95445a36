"""Speedup of ``softarm.sweep`` on a LocalCluster over the same tasks run serially.

    python bench/bench_sweep.py [--workers 2] [--repeats 3] [--tasks 16]

Cases: ``probe_cpu`` (fixed CPU work per task, small matrix products: the CPU-bound case),
``segment_failures`` (real tracking runs: hydrogel arm, N 40, 30 s of bending, one failed
segment), ``noop`` (empty tasks: the machinery alone). Serial and parallel runs are interleaved
``--repeats`` times in one process; medians are printed. The cluster is started once and its
start-up time is reported apart (``cluster_startup_s``). Each run writes its own fresh Parquet
file and journal, so the measured time includes persisting every row.

Fields: ``tasks``, ``workers``, ``serial_s``, ``parallel_s``, ``speedup`` (serial / parallel),
``overhead_ms_per_task`` = (workers x parallel_s - sum of the tasks' own wall times) / tasks,
i.e. worker time per task not spent in the task (scheduling, transfer, journal), and the load
average before and after (the machine may be shared; rerun on a quiet one). For the probe
tasks, ``cores_used_serial`` / ``cores_used_parallel`` = the tasks' CPU seconds / wall seconds:
how many cores the runs actually got (on a Linux machine with scheduler autogroups, all
processes of one session share one session's CPU share, so on a busy shared machine the
parallel run gets no more CPU than the serial one).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time


def _spec(case: str, n: int, out: str, probe_iter: int = 4000):
    from softarm.sweep import spec_from_dict

    if case == "probe_cpu":
        return spec_from_dict({"study": "probe", "output": out, "figure": False,
                               "fixed": {"n_iter": probe_iter}, "grid": {"x": [float(i) for i in range(n)]}})
    if case == "noop":
        return spec_from_dict({"study": "probe", "output": out, "figure": False,
                               "grid": {"x": [float(i) for i in range(n)]}})
    segs = [[i % 8] for i in range(n)]
    return spec_from_dict({"study": "segment_failures", "output": out, "figure": False,
                           "fixed": {"arm": "hydrogel", "N": 40, "duration_s": 30.0},
                           "grid": {"failed_segments": segs[:8] if n >= 8 else segs,
                                    "law": ["inverse_dynamics", "literal"][: max(1, n // 8)]}})


def _payload_bytes(spec, rows) -> tuple[float, float]:
    """Mean pickled size [bytes] of what the client sends per task (function reference, study
    import path, key, parameters, seed) and of the row a worker returns."""
    import cloudpickle
    from softarm.sweep import expand
    from softarm.sweep.registry import lookup
    from softarm.sweep.task import execute

    study = lookup(spec.study)
    tasks = expand(spec)
    sent = [len(cloudpickle.dumps((execute, study.task, study.name, k, p, s))) for k, p, s in tasks]
    back = [len(cloudpickle.dumps(r)) for r in rows]
    return statistics.mean(sent), statistics.mean(back)


def _loadavg() -> float:
    try:
        with open("/proc/loadavg") as fh:
            return float(fh.read().split()[0])
    except OSError:
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", type=int, default=16)
    ap.add_argument("--probe-iter", type=int, default=4000,
                    help="iterations of a probe_cpu task (4000: about 0.15 s on a quiet core)")
    ap.add_argument("--cases", nargs="*", default=["probe_cpu", "segment_failures", "noop"])
    a = ap.parse_args(argv)
    from softarm.sweep import run_sweep
    from softarm.sweep.cluster import connect

    load0 = _loadavg()
    t0 = time.perf_counter()
    client, cluster = connect(None, workers=a.workers)
    startup = time.perf_counter() - t0
    records = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for case in a.cases:
                ser, par, over, cores_s, cores_p = [], [], [], [], []
                for rep in range(a.repeats):
                    spec = _spec(case, a.tasks, os.path.join(tmp, f"{case}_s{rep}.parquet"), a.probe_iter)
                    ts = time.perf_counter()
                    sres = run_sweep(spec, serial=True, progress=False)
                    ser.append(time.perf_counter() - ts)
                    spec = _spec(case, a.tasks, os.path.join(tmp, f"{case}_p{rep}.parquet"), a.probe_iter)
                    tp = time.perf_counter()
                    res = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False)
                    par.append(time.perf_counter() - tp)
                    busy = sum(r["wall_time_s"] for r in res.rows)
                    over.append(1e3 * (a.workers * par[-1] - busy) / res.n_tasks)
                    if "cpu_s" in res.rows[0]:  # cores actually given to the tasks
                        cores_s.append(sum(r["cpu_s"] for r in sres.rows) / ser[-1])
                        cores_p.append(sum(r["cpu_s"] for r in res.rows) / par[-1])
                    print(f"[bench_sweep] {case} repeat {rep}: serial {ser[-1]:.2f} s, "
                          f"parallel {par[-1]:.2f} s", file=sys.stderr)
                s, p = statistics.median(ser), statistics.median(par)
                sent, back = _payload_bytes(spec, res.rows)
                records.append({"case": case, "tasks": res.n_tasks, "workers": a.workers,
                                "repeats": a.repeats, "serial_s": s, "parallel_s": p,
                                "speedup": s / p, "overhead_ms_per_task": statistics.median(over),
                                "serial_s_min": min(ser), "parallel_s_min": min(par),
                                "cluster_startup_s": startup, "bytes_sent_per_task": sent,
                                "bytes_returned_per_task": back,
                                "task_wall_s_median": statistics.median(r["wall_time_s"] for r in res.rows),
                                "cores_used_serial": statistics.median(cores_s) if cores_s else None,
                                "cores_used_parallel": statistics.median(cores_p) if cores_p else None})
    finally:
        client.close()
        cluster.close()
    load1 = _loadavg()
    for r in records:
        r["loadavg_1min_before"] = load0
        r["loadavg_1min_after"] = load1
    print(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
