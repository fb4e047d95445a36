"""Limit OpenBLAS threads at run time.

The LMI half-steps do thousands of small (50-250) factorizations; on a small shared machine a
multi-threaded OpenBLAS spends most of that time spinning (a 240 x 240 Cholesky measured 12 ms
with threads against 0.5 ms with one). ``limit_blas_threads`` calls OpenBLAS's own setter in
every OpenBLAS library loaded into the process (numpy's and scipy's bundled copies).
"""

from __future__ import annotations

import ctypes

_SETTERS = ("openblas_set_num_threads", "openblas_set_num_threads64_",
            "scipy_openblas_set_num_threads", "scipy_openblas_set_num_threads64_")


def _libs():
    import numpy  # noqa: F401  (make sure numpy's BLAS is loaded)
    import scipy.linalg  # noqa: F401

    paths = set()
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                parts = line.split()
                if len(parts) >= 6 and "openblas" in parts[-1].lower():
                    paths.add(parts[-1])
    except OSError:
        return []
    libs = []
    for p in sorted(paths):
        try:
            libs.append(ctypes.CDLL(p))
        except OSError:
            continue
    return libs


def blas_threads() -> int:
    """Current OpenBLAS thread count (of the first loaded OpenBLAS; 0 if none found)."""
    for lib in _libs():
        for name in ("openblas_get_num_threads", "openblas_get_num_threads64_",
                     "scipy_openblas_get_num_threads", "scipy_openblas_get_num_threads64_"):
            fn = getattr(lib, name, None)
            if fn is not None:
                return int(fn())
    return 0


def limit_blas_threads(n: int = 1) -> int:
    """Set the thread count of every loaded OpenBLAS to ``n``; returns how many were set."""
    count = 0
    for lib in _libs():
        for name in _SETTERS:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(int(n))
                count += 1
                break
    return count
