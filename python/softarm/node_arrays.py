"""The one check of arrays along the rod: one row per node, (N+1, 3), finite.

Used by the rod description, the simulator's loads and the tracking references, so every
caller gets the same message for the same mistake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["node_rows"]


def node_rows(name: str, value, n_nodes: int, *, broadcast: bool = True) -> np.ndarray:
    """``value`` as a C-contiguous float array (n_nodes, 3), or a ValueError naming ``name``.

    Parameters
    ----------
    name : str
        Parameter name for the error message.
    value : array_like
        (N+1, 3), or (3,) (the same row at every node) when ``broadcast``.
    n_nodes : int
        N + 1.
    """
    a = np.asarray(value, dtype=float)
    if broadcast and a.shape == (3,):
        a = np.tile(a, (n_nodes, 1))
    if a.shape != (n_nodes, 3):
        allowed = "(3,) or (N+1, 3)" if broadcast else "(N+1, 3)"
        raise ValueError(f"{name} must have shape {allowed} = ({n_nodes}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = int(np.argwhere(~np.isfinite(a))[0, 0])
        raise ValueError(f"{name} contains NaN or inf (first at node {bad})")
    return np.ascontiguousarray(a)
