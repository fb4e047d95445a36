"""Figures of rods: 3-D snapshots with rings marking virtual segments (as in Fig. 3.2)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def ring_nodes(n_nodes: int, rings: int = 8) -> np.ndarray:
    """Node indices of the ring positions: segment boundaries of ``rings`` virtual segments."""
    return np.unique(np.round(np.linspace(0, n_nodes - 1, rings + 1)).astype(int))


def draw_rod(ax, p: np.ndarray, R: np.ndarray, radius: np.ndarray, rings: int = 8,
             color: str = "tab:blue") -> None:
    """Draw one rod configuration on a 3-D axis.

    p : (N+1, 3) positions [m]; R : (N+1, 3, 3) orientations; radius : (N+1,) [m].
    The backbone is a line, the section outline a circle at each of the ``rings`` boundaries.
    """
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, lw=2)
    phi = np.linspace(0, 2 * np.pi, 40)
    for j in ring_nodes(len(p), rings):
        circle = (R[j] @ np.stack([np.cos(phi), np.sin(phi), 0 * phi]) * radius[j]).T + p[j]
        ax.plot(circle[:, 0], circle[:, 1], circle[:, 2], color="k", lw=1)


def snapshots(path, times, positions, rotations, radius, rings: int = 8, title: str = "") -> None:
    """Save a row of 3-D snapshots (one per time) to ``path``.

    positions : (K, N+1, 3), rotations : (K, N+1, 3, 3), radius : (N+1,), times : (K,) [s].
    """
    k = len(times)
    fig = plt.figure(figsize=(3.2 * k, 3.4))
    lo, hi = positions.reshape(-1, 3).min(0), positions.reshape(-1, 3).max(0)
    span = float(np.max(hi - lo)) or 1.0
    mid = 0.5 * (lo + hi)
    for i in range(k):
        ax = fig.add_subplot(1, k, i + 1, projection="3d")
        draw_rod(ax, positions[i], rotations[i], radius, rings)
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), range(3)):
            set_lim(mid[c] - 0.6 * span, mid[c] + 0.6 * span)
        ax.set_title(f"t = {times[i]:.3g} s", fontsize=9)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
        ax.set_zlabel("z [m]", fontsize=7)
        ax.tick_params(labelsize=6)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
