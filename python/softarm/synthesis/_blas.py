"""Limit BLAS threads at run time (threadpoolctl).

The LMI half-steps do thousands of small (50-250) factorizations; on a small shared machine a
multi-threaded OpenBLAS spends most of that time spinning (a 240 x 240 Cholesky measured 12 ms
with threads against 0.5 ms with one). threadpoolctl finds every BLAS loaded into the process
(numpy's and scipy's bundled copies) and sets their thread counts.
"""

from __future__ import annotations

from threadpoolctl import threadpool_info, threadpool_limits


def blas_threads() -> int:
    """Current thread count of the first loaded BLAS (0 if none is loaded)."""
    import numpy  # noqa: F401  (make sure numpy's BLAS is loaded)

    pools = [p for p in threadpool_info() if p.get("user_api") == "blas"]
    return int(pools[0]["num_threads"]) if pools else 0


def limit_blas_threads(n: int = 1) -> int:
    """Set the thread count of every loaded BLAS to ``n``; returns how many libraries were set."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401

    threadpool_limits(limits=int(n), user_api="blas")
    return sum(1 for p in threadpool_info() if p.get("user_api") == "blas")
