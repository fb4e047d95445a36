"""Actuator-failure robustness of the Section 3.1 tracking controller (a sweep study).

One task: an arm of Table 3.1 (``"hydrogel"`` in water or the literal ``"silicone"`` in air)
tracks one of the Section 3.1.3 references with the decentralized controller (3.10)-(3.11)
while the nodes of ``failed_segments`` (0-based, of 8) get no actuation
(``TrackingController.set_failed_segments``). The arm, reference and start are those of
``softarm reproduce cosserat-tracking`` (:func:`softarm.experiments.cosserat_tracking.run_case`),
so the 0-failure row equals that command's result for the same N, dt and duration.

Metrics: average NRMSE over nodes [%] of the tracked components, over all nodes, the healthy
nodes and the failed ones; a run whose boundary-value solve fails is an outcome of the study
(``converged = False`` with the time it diverged), not a task error.
"""

from __future__ import annotations

import re
import time

import numpy as np

#: Tracked (field, component) per case, as in the reproduce command.
_COMPONENTS = {"bending": (("u", 0), ("u", 1)), "torsion": (("u", 2),),
               "shear": (("v", 0), ("v", 1)), "extension": (("v", 2),)}


def run_task(arm: str, failed_segments: list, case: str = "bending", duration_s: float = 120.0,
             N: int | None = None, dt_s: float = 0.1, law: str = "inverse_dynamics") -> dict:
    """Track ``case`` on ``arm`` with ``failed_segments`` unactuated; return the NRMSE metrics.

    Parameters
    ----------
    arm : "hydrogel" or "silicone" (Table 3.1).
    failed_segments : 0-based indices of the failed segments (of the controller's 8).
    case : "bending", "torsion", "shear" or "extension" (Section 3.1.3).
    duration_s : simulated time [s]; N : nodes - 1 (None: the preset's); dt_s : time step [s].
    law : "inverse_dynamics" or "literal" (see docs/cosserat_tracking.md).

    Returns
    -------
    dict with ``n_failed_segments``, ``failed_label`` (1-based, as the dissertation counts),
    ``converged``, ``diverged_at_s``, ``nrmse_percent`` (mean over the tracked components of
    the average NRMSE over all nodes), ``healthy_nrmse_percent``, ``failed_nrmse_percent``,
    per-component ``nrmse_<c>_percent``, ``steps`` and ``us_per_step``.
    """
    from softarm.experiments.cosserat_tracking import component_nrmse, run_case
    from softarm.simulator import ConvergenceError

    if case not in _COMPONENTS:
        raise ValueError(f"case must be one of {sorted(_COMPONENTS)}, got {case!r}")
    segs = sorted(int(s) for s in failed_segments)
    if len(set(segs)) != len(segs):
        raise ValueError(f"failed_segments has repeated entries: {failed_segments!r}")
    out: dict = {"n_failed_segments": len(segs),
                 "failed_label": ",".join(str(s + 1) for s in segs) or "none",
                 "converged": True, "diverged_at_s": None}
    t0 = time.perf_counter()
    try:
        ctl, res = run_case(arm, case, law=law, N=N, dt=dt_s, duration=duration_s,
                            failed_segments=segs)
    except ConvergenceError as exc:
        out.update(converged=False, diverged_at_s=_divergence_time(exc),
                   divergence=str(exc).split(":")[0])
        return out
    failed = np.isin(ctl.segments, segs)
    comps = _COMPONENTS[case]
    groups = {"": None, "healthy_": np.flatnonzero(~failed), "failed_": np.flatnonzero(failed)}
    for prefix, nodes in groups.items():
        if nodes is not None and nodes.size == 0:
            out[f"{prefix}nrmse_percent"] = None
            continue
        vals = [component_nrmse(res, f, i, nodes) for f, i in comps]
        out[f"{prefix}nrmse_percent"] = float(np.mean(vals))
        if prefix == "":
            for (f, i), v in zip(comps, vals):
                out[f"nrmse_{f}_{'xyz'[i]}_percent"] = float(v)
    steps = len(res.t) - 1
    out["steps"] = steps
    out["us_per_step"] = 1e6 * (time.perf_counter() - t0) / max(steps, 1)
    return out


def _divergence_time(exc: Exception) -> float | None:
    """Simulated time [s] at which the solve failed (from the exception or its message)."""
    t = getattr(exc, "time", None)
    if t is not None:
        return float(t)
    m = re.search(r"at t = ([-+0-9.eE]+) s", str(exc))
    return float(m.group(1)) if m else None


def figure(rows: list[dict], path: str) -> None:
    """Per arm: NRMSE against the position of one failed segment, the pair map for two failed
    segments, and the spread over every pattern for 0, 1, 2 and 4 failures (log scale)."""

    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok"]
    arms = sorted({r["arm"] for r in ok})
    if not arms:
        raise ValueError("no finished task to plot")
    fig, axes = plt.subplots(len(arms), 3, figsize=(15, 4.2 * len(arms)), squeeze=False)
    for row_axes, arm in zip(axes, arms):
        mine = [r for r in ok if r["arm"] == arm]
        base = [r["nrmse_percent"] for r in mine if r["n_failed_segments"] == 0 and r["converged"]]
        ax = row_axes[0]
        single = sorted((r for r in mine if r["n_failed_segments"] == 1),
                        key=lambda r: r["failed_segments"][0])
        pos = [r["failed_segments"][0] + 1 for r in single]
        ax.bar(pos, [r["nrmse_percent"] if r["converged"] else np.nan for r in single],
               color="tab:blue", label="all nodes")
        ax.plot(pos, [r["healthy_nrmse_percent"] if r["converged"] else np.nan for r in single],
                "ko", label="healthy nodes")
        for p, r in zip(pos, single):
            if not r["converged"]:
                ax.text(p, 1, "diverged", rotation=90, ha="center", fontsize=7)
        if base:
            ax.axhline(base[0], color="tab:green", ls="--", label="no failure")
        ax.set_yscale("log")
        ax.set_xlabel("failed segment (1 = base)")
        ax.set_ylabel("average NRMSE over nodes [%]")
        ax.set_title(f"{arm}: one segment failed")
        ax.legend(fontsize=7)
        ax = row_axes[1]
        pair = np.full((8, 8), np.nan)
        for r in mine:
            if r["n_failed_segments"] == 2 and r["converged"]:
                i, j = r["failed_segments"]
                pair[i, j] = pair[j, i] = r["nrmse_percent"]
        im = ax.imshow(np.log10(pair), origin="lower", cmap="viridis",
                       extent=(0.5, 8.5, 0.5, 8.5))
        fig.colorbar(im, ax=ax, label="log10 NRMSE [%]")
        ax.set_xlabel("failed segment")
        ax.set_ylabel("failed segment")
        ax.set_title(f"{arm}: two segments failed (blank: diverged or not run)")
        ax = row_axes[2]
        ks = sorted({r["n_failed_segments"] for r in mine})
        data, labels = [], []
        for k in ks:
            vals = [r["nrmse_percent"] for r in mine if r["n_failed_segments"] == k and r["converged"]]
            n_all = sum(r["n_failed_segments"] == k for r in mine)
            data.append(vals if vals else [np.nan])
            labels.append(f"{k}\n({len(vals)}/{n_all} conv.)")
        ax.boxplot(data, showfliers=False)
        for x, vals in enumerate(data, start=1):
            jitter = np.linspace(-0.15, 0.15, len(vals)) if len(vals) > 1 else [0.0]
            ax.plot(x + np.asarray(jitter), vals, ".", color="tab:orange", ms=4)
        ax.set_xticks(range(1, len(ks) + 1), labels)
        ax.set_yscale("log")
        ax.set_xlabel("number of failed segments (every pattern in the sweep)")
        ax.set_ylabel("average NRMSE over nodes [%]")
        ax.set_title(f"{arm}: spread over failure patterns")
    case = ok[0].get("case", "bending")
    fig.suptitle(f"Section 3.1 tracking ({case}) with unactuated segments, arms of Table 3.1")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
