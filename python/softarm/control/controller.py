"""Decentralized inverse-dynamics configuration tracking (Section 3.1.2, (3.10)-(3.21)).

>>> from softarm import presets
>>> from softarm.simulator import Simulator
>>> from softarm.control import TrackingController, references
>>> rod = presets.hydrogel_arm()
>>> sim = Simulator(rod, dt=0.1, gravity=(0, 0, -9.81), fluid_density=1000)
>>> ctl = TrackingController(sim, references.bending(rod.s, rod.length))
>>> ctl.start()                     # rest at the reference's t = 0 configuration
>>> res = ctl.run(duration=10.0)    # arrays (T, N+1, 3)

It is also a Controller of the one loop (:func:`softarm.run`): the idealized controller of
Section 3.1, whose actuation is the per-node wrench inside the core, so it returns no actuator
commands; called at t it sets the law's reference for the step to t + dt. ``run`` above is a
thin wrapper over :func:`softarm.run` with a per-step reference (a step hook of the plant).

The control law is a C++ term evaluated at every stage of the arc-length integration
(Algorithm 4, lines 5-8); see ``cpp/include/softarm/controller.hpp`` and docs/cosserat_tracking.md.
``law="inverse_dynamics"`` (default) enforces the closed loop (3.17) through the rod model;
``law="literal"`` applies (3.10) as printed (a distributed force/moment equal to the PD bracket).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from softarm._native import core
from softarm.control.references import Reference, ReferenceSample
from softarm.recorded import Recorded
from softarm.simulator import Simulator

__all__ = ["TrackingController", "TrackingOutputs", "TrackingResult", "segment_of_nodes"]


def segment_of_nodes(n_nodes: int, n_segments: int) -> np.ndarray:
    """Segment index (0 .. n_segments-1) of each node, shape (N+1,).

    Segment k spans s in [k L / n_segments, (k+1) L / n_segments); a node on a boundary belongs
    to the distal segment, the tip node to the last segment.
    """
    if n_segments < 1 or n_segments > n_nodes - 1:
        raise ValueError(f"n_segments must be in [1, N] = [1, {n_nodes - 1}], got {n_segments}")
    N = n_nodes - 1
    return np.minimum((np.arange(n_nodes) * n_segments) // N, n_segments - 1)


@dataclass
class TrackingResult(Recorded):
    """Recorded closed-loop run. ``t`` (T,); ``v``, ``u``, references, ``f_a``, ``l_a``, ``p``
    (T, N+1, 3); ``R`` (T, N+1, 3, 3); ``area`` (T, N+1) [m^2]; ``tip_force``, ``tip_moment``
    (T, 3). Forces per unit length [N/m], moments [N m/m], global frame; ``f_a_local`` and
    ``l_a_local`` are the same in each section's local frame."""

    t: np.ndarray
    v: np.ndarray
    u: np.ndarray
    v_ref: np.ndarray
    u_ref: np.ndarray
    f_a: np.ndarray
    l_a: np.ndarray
    f_a_local: np.ndarray
    l_a_local: np.ndarray
    p: np.ndarray
    R: np.ndarray
    area: np.ndarray
    tip_force: np.ndarray
    tip_moment: np.ndarray
    wall_time_s: float

    def _arrays(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def _from_arrays(cls, d: dict) -> TrackingResult:
        return cls(**{k: (float(v) if k == "wall_time_s" else v) for k, v in d.items()})


class TrackingController:
    """The per-node tracking controller attached to a :class:`softarm.simulator.Simulator`.

    Parameters
    ----------
    sim : Simulator
        The simulated arm (its environment loads are compensated by the law, (3.10)).
    reference : Reference
        Desired configuration (see :mod:`softarm.control.references`).
    law : {"inverse_dynamics", "literal"}
        Realization of (3.10); see the module docstring.
    feedforward : {"bdf", "analytic"}
        Reference derivatives used by the law: the BDF (3.3) of the reference samples (consistent
        with the time discretization, default) or the reference's own derivatives.
    v1, p1, v2, p2 : float or array (N+1,)
        Gain coefficients of (3.11) (>= 0; the dissertation uses 1).
    n_segments : int
        Number of (virtual) segments for :meth:`set_failed_segments` (Table 3.1: 8).
    """

    def __init__(self, sim: Simulator, reference: Reference, *, law: str = "inverse_dynamics",
                 feedforward: str = "bdf", v1=1.0, p1=1.0, v2=1.0, p2=1.0, n_segments: int = 8):
        if not isinstance(sim, Simulator):
            raise TypeError(f"sim must be a softarm Simulator, got {type(sim).__name__}")
        if not isinstance(reference, Reference):
            raise TypeError(f"reference must be a softarm.control Reference, got {type(reference).__name__}")
        nn = sim.rod.n_nodes
        if reference.n_nodes != nn:
            raise ValueError(f"reference has {reference.n_nodes} nodes, the rod has N+1 = {nn}")
        if any(isinstance(term, TrackingController) for term in sim.terms):
            raise ValueError("this Simulator already has a TrackingController (one per simulator: "
                             "the controller owns the distal actuator's tip wrench)")
        self.sim = sim
        self.reference = reference
        self.n_nodes = nn
        self.segments = segment_of_nodes(nn, n_segments)
        self.n_segments = n_segments
        self._c = core.TrackingController(sim.native, law, feedforward)
        sim.attach(self)  # the C++ simulator holds a pointer to the term
        self._area0 = sim.rod.area()
        self.set_gains(v1=v1, p1=p1, v2=v2, p2=p2)

    # ----- parameters ----------------------------------------------------------------------
    @property
    def law(self) -> str:
        return self._c.law

    @property
    def feedforward(self) -> str:
        return self._c.feedforward

    def set_gains(self, *, v1=None, p1=None, v2=None, p2=None) -> None:
        """Set gain coefficients of (3.11): scalars or arrays (N+1,), finite and >= 0."""
        for name, val in (("v1", v1), ("p1", p1), ("v2", v2), ("p2", p2)):
            if val is None:
                continue
            a = np.asarray(val, dtype=float)
            if a.ndim == 0:
                a = np.full(self.n_nodes, float(a))
            if a.shape != (self.n_nodes,):
                raise ValueError(f"{name} must be a scalar or shape (N+1,) = ({self.n_nodes},), got {a.shape}")
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name} must be finite and >= 0")
            setattr(self._c, name, np.ascontiguousarray(a))

    def gains(self) -> dict[str, np.ndarray]:
        """Current coefficients v1, p1, v2, p2, each (N+1,)."""
        return {k: np.asarray(getattr(self._c, k)) for k in ("v1", "p1", "v2", "p2")}

    def gain_matrices(self, k: int) -> dict[str, np.ndarray]:
        """Diagonals of K_m1 [kg/m], K_v1 [N s], K_p1 [N], K_m2 [kg m], K_v2 [N m^2 s], K_p2
        [N m^2] of (3.11) at evaluation point k (2j = node j, 2j+1 = midpoint), current section."""
        return {key: np.asarray(val) for key, val in self._c.gains(int(k)).items()}

    def closed_loop_gains(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(K'_v [1/s], K'_p [1/s^2]) diagonals of (3.19) at node j, order (v_x, v_y, v_z, u_x, u_y, u_z)."""
        kv, kp = self._c.closed_loop_gains(int(j))
        return np.asarray(kv).ravel(), np.asarray(kp).ravel()

    @property
    def active(self) -> np.ndarray:
        """Actuation mask per node, (N+1,): 1 actuated, 0 failed."""
        return np.asarray(self._c.active)

    def set_failed_nodes(self, nodes) -> None:
        """Switch off the actuation of the given node indices (all others on)."""
        idx = np.asarray(nodes, dtype=int).ravel()
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_nodes):
            raise ValueError(f"node indices must be in [0, N] = [0, {self.n_nodes - 1}]")
        mask = np.ones(self.n_nodes)
        mask[idx] = 0.0
        self._c.active = mask

    def set_failed_segments(self, segments) -> None:
        """Switch off the actuation of every node of the given segments (0 = proximal)."""
        seg = np.asarray(segments, dtype=int).ravel()
        if seg.size and (seg.min() < 0 or seg.max() >= self.n_segments):
            raise ValueError(f"segment indices must be in [0, {self.n_segments - 1}]")
        self.set_failed_nodes(np.flatnonzero(np.isin(self.segments, seg)))

    # ----- stepping ------------------------------------------------------------------------
    def _apply(self, t: float) -> ReferenceSample:
        r = self.reference.sample(t)
        if r.area_ratio is not None:  # (3.27) / (3.28): section area from the reference
            self.sim.set_area(self._area0 * r.area_ratio)
        self._c.set_reference(r.v, r.u, r.v_t, r.v_tt, r.u_t, r.u_tt)
        return r

    def start(self, at_reference: bool = True) -> None:
        """Put the arm at rest: at the reference's configuration at the current time (static
        solve with the controller, default) or, with ``at_reference=False``, undeformed."""
        if at_reference:
            self._apply(self.sim.time)
            self._c.prepare_static()
            self.sim.solve_static()
        else:  # the undeformed rod: reset with the actuation switched off
            self._apply(self.sim.time)  # the reference before the first step (no jump)
            mask = self.active
            self._c.active = np.zeros(self.n_nodes)
            try:
                self.sim.native.reset(self.sim.time)
            finally:
                self._c.active = mask

    def step(self) -> ReferenceSample:
        """Advance one step of dt tracking the reference at the new time; returns that sample.
        Raises softarm ConvergenceError (state unchanged) if the step's solve fails."""
        r = self._apply(self.sim.time + self.sim.dt)
        self.sim.step()
        return r

    # ----- the one loop --------------------------------------------------------------------
    def __call__(self, t: float, measurement=None, reference=None) -> dict:
        """Controller protocol of :func:`softarm.run`: set the law's reference for the step from
        t to t + dt (held for the whole control period if the loop runs slower than 1 / dt).
        Returns no actuator commands: the law acts as the per-node wrench inside the core."""
        self._apply(t + self.sim.dt)
        return {}

    def plant(self):
        """A :class:`softarm.plant.SimulatedArm` over this controller's simulator that samples
        the reference at every simulation step, with sensors for the strains, pose and the
        law's outputs (``v``, ``u``, ``p``, ``R``, ``f_a``, ``l_a``, ``tip_force``, ``tip_moment``)."""
        from softarm.plant import NodeStates, SimulatedArm

        sensors = [NodeStates(k, name=k) for k in ("v", "u", "p", "R")] + [TrackingOutputs(self)]
        arm = SimulatedArm.from_simulator(self.sim, sensors=sensors)
        arm.step_hooks.append(self._apply)
        return arm

    def run(self, duration: float, *, progress: bool = False, every: int = 1) -> TrackingResult:
        """Step for ``duration`` [s] from the current state and record (every ``every`` steps;
        the initial state is recorded too). A thin wrapper over :func:`softarm.run`."""
        from softarm.plant import run as run_loop

        n_steps = round(duration / self.sim.dt)
        if n_steps < 0 or every < 1:
            raise ValueError("duration must be >= 0 and every >= 1")
        chunks, rest = divmod(n_steps, every)
        period = every * self.sim.dt
        arm = self.plant()
        res = run_loop(arm, None, self.reference, duration=chunks * period, rate_hz=1.0 / period,
                       reset=False, progress=progress)
        if rest:
            arm.advance(self.sim.time + rest * self.sim.dt)
        wall = float(res.meta["wall_time_s"])
        meas = {k: np.concatenate([v, res.final_measurement[k][None]])
                for k, v in res.measurements.items()}
        t_end = float(res.final_measurement["t"])
        r_end = self.reference.sample(t_end)
        refs = {k: np.concatenate([res.references[k], np.asarray(getattr(r_end, k))[None]])
                if k in res.references else np.asarray(getattr(r_end, k))[None]
                for k in ("v", "u")}
        ratios = [None] * len(res.t) + [r_end.area_ratio]
        if "area_ratio" in res.references:
            ratios[:len(res.t)] = list(res.references["area_ratio"])
        area = np.array([self._area0 * (1.0 if r is None else r) for r in ratios])
        Rt = np.swapaxes(meas["R"], -1, -2)
        f_loc = np.einsum("tnij,tnj->tni", Rt, meas["f_a"])
        l_loc = np.einsum("tnij,tnj->tni", Rt, meas["l_a"])
        return TrackingResult(t=meas["t"], v=meas["v"], u=meas["u"], v_ref=refs["v"],
                              u_ref=refs["u"], f_a=meas["f_a"], l_a=meas["l_a"], f_a_local=f_loc,
                              l_a_local=l_loc, p=meas["p"], R=meas["R"], area=area,
                              tip_force=meas["tip_force"], tip_moment=meas["tip_moment"],
                              wall_time_s=wall)


class TrackingOutputs:
    """Sensor of the Section 3.1 law's outputs: ``f_a``, ``l_a`` (N+1, 3) [N/m], [N m/m] and
    ``tip_force`` [N], ``tip_moment`` [N m] (3,), global frame."""

    name = "tracking"

    def __init__(self, controller: TrackingController):
        self.controller = controller

    def bind(self, rod) -> None:
        pass

    def read_all(self, arm) -> dict[str, np.ndarray]:
        c = self.controller._c
        return {"f_a": np.asarray(c.f_a), "l_a": np.asarray(c.l_a),
                "tip_force": np.asarray(c.tip_force), "tip_moment": np.asarray(c.tip_moment)}
