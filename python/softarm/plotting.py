"""Figures of rods: 3-D snapshots with rings marking virtual segments (as in Fig. 3.2).

Importing this module never selects a matplotlib backend: a notebook keeps its own, and a
machine without a display falls back to Agg by matplotlib's own rules.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["draw_rod", "plt", "ring_nodes", "section_outline", "snapshots"]


def ring_nodes(n_nodes: int, rings: int = 8) -> np.ndarray:
    """Node indices of the ring positions: segment boundaries of ``rings`` virtual segments."""
    return np.unique(np.round(np.linspace(0, n_nodes - 1, rings + 1)).astype(int))


def section_outline(section, n_nodes: int, points: int = 40) -> np.ndarray:
    """Outline of each node's cross-section in its local x-y plane [m], shape (N+1, M, 3).

    ``section`` is a radius array (N+1,) or a scalar radius (circles), or a :class:`~softarm.Rod`
    (circular or rectangular: width along local x, height along local y).
    """
    from softarm.rod import Rod

    if isinstance(section, Rod):
        shape, a, b = section.section_dims()
        if shape == "rectangular":
            # corners in order, closed: (+w/2, +h/2) -> (-w/2, +h/2) -> ... -> back to the start
            cx = np.array([1, -1, -1, 1, 1]) * 0.5
            cy = np.array([1, 1, -1, -1, 1]) * 0.5
            out = np.zeros((len(a), 5, 3))
            out[:, :, 0] = a[:, None] * cx
            out[:, :, 1] = b[:, None] * cy
            return out
        section = a
    radius = np.broadcast_to(np.asarray(section, dtype=float), (n_nodes,))
    phi = np.linspace(0.0, 2.0 * np.pi, points)
    out = np.zeros((n_nodes, points, 3))
    out[:, :, 0] = radius[:, None] * np.cos(phi)
    out[:, :, 1] = radius[:, None] * np.sin(phi)
    return out


def draw_rod(ax, p: np.ndarray, R: np.ndarray, section, rings: int = 8,
             color: str = "tab:blue") -> None:
    """Draw one rod configuration on a 3-D axis.

    p : (N+1, 3) positions [m]; R : (N+1, 3, 3) orientations; section : radius (N+1,) [m] or a
    :class:`~softarm.Rod` (any section shape). The backbone is a line, the section outline is
    drawn at each of the ``rings`` segment boundaries.
    """
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, lw=2)
    outline = section_outline(section, len(p))
    for j in ring_nodes(len(p), rings):
        ring = outline[j] @ R[j].T + p[j]
        ax.plot(ring[:, 0], ring[:, 1], ring[:, 2], color="k", lw=1)


def snapshots(path, times, positions, rotations, section, rings: int = 8,
              title: str = "") -> None:
    """Save a row of 3-D snapshots (one per time) to ``path``.

    positions : (K, N+1, 3) [m], rotations : (K, N+1, 3, 3), section : radius (N+1,) [m] or a
    :class:`~softarm.Rod`, times : (K,) [s]. All panels share equal axis limits, so motion
    between them is visible at its true scale.
    """
    k = len(times)
    fig = plt.figure(figsize=(3.4 * k, 3.8))
    lo, hi = positions.reshape(-1, 3).min(0), positions.reshape(-1, 3).max(0)
    span = float(np.max(hi - lo)) or 1.0
    mid = 0.5 * (lo + hi)
    for i in range(k):
        ax = fig.add_subplot(1, k, i + 1, projection="3d")
        draw_rod(ax, positions[i], rotations[i], section, rings)
        for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), range(3)):
            set_lim(mid[c] - 0.6 * span, mid[c] + 0.6 * span)
        ax.set_box_aspect((1, 1, 1))
        ax.set_title(f"t = {times[i]:.3g} s", fontsize=9)
        ax.set_xlabel("x [m]", fontsize=7, labelpad=-2)
        ax.set_ylabel("y [m]", fontsize=7, labelpad=-2)
        ax.set_zlabel("z [m]", fontsize=7, labelpad=-2)
        ax.tick_params(labelsize=5, pad=0)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(plt.MaxNLocator(3))
    if title:
        fig.suptitle(title)
    fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.86, wspace=0.15)
    fig.savefig(path, dpi=120)
    plt.close(fig)
