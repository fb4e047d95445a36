"""A probe study for the sweep machinery: burns a given CPU time, optionally fails.

Used by the tests (failing tasks, killed workers and clients) and by bench/bench_sweep.py to
measure per-task overhead. With ``trace_dir`` each execution leaves a file named after ``x``,
so a test can count how often a task really ran.
"""

from __future__ import annotations

import os
import time
import uuid

import numpy as np


def run_task(x: float = 0.0, work_s: float = 0.0, n_iter: int = 0, fail: bool = False,
             trace_dir: str | None = None, seed: int | None = None) -> dict:
    """Spin the CPU for ``work_s`` seconds and then ``n_iter`` fixed iterations (small matrix
    products, single-threaded BLAS: a fixed amount of work for speedup measurements), then
    return ``{"y": x**2, "u": a uniform draw from the task's seed, "iterations": n,
    "cpu_s": CPU time of this process during the task}``; raise ValueError if ``fail``."""
    if work_s < 0:
        raise ValueError(f"work_s must be >= 0 [s], got {work_s}")
    if trace_dir is not None:
        with open(os.path.join(trace_dir, f"x={x!r}.{uuid.uuid4().hex}"), "w") as fh:
            fh.write(str(os.getpid()))
    cpu0 = time.process_time()
    rng = np.random.default_rng(seed)
    a = rng.standard_normal((40, 40)) / 40
    n = 0
    t_end = time.perf_counter() + work_s
    while time.perf_counter() < t_end:
        a = np.tanh(a @ a + 0.1)
        n += 1
    for _ in range(int(n_iter)):
        a = np.tanh(a @ a + 0.1)
        n += 1
    if fail:
        raise ValueError(f"probe asked to fail at x = {x}")
    return {"y": float(x) ** 2, "u": float(np.random.default_rng(seed).uniform()), "iterations": n,
            "cpu_s": time.process_time() - cpu0}
