"""Time-domain simulation of a Cosserat rod: BDF-alpha in time, shooting in arc length.

>>> from softarm import presets
>>> sim = Simulator(presets.hydrogel_arm(), dt=0.1, gravity=(0, 0, -9.81), fluid_density=1000)
>>> traj = sim.run(duration=5.0)          # arrays shaped (T, N+1, 3)

Conventions: SI units, global frame for positions, forces and moments (n, m, external loads),
local (cross-section) frame for the strains v, u and velocities q, w, as in Section 3.1.1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softarm._native import ConvergenceError, core
from softarm.quaternions import quaternion_wxyz
from softarm.recorded import Recorded
from softarm.rod import Rod

__all__ = ["ConvergenceError", "Simulator", "Trajectory", "quaternion_wxyz"]

_FIELDS = ("p", "R", "v", "u", "q", "w", "n", "m")


@dataclass
class Trajectory(Recorded):
    """Recorded states. ``t`` has shape (T,); vector fields (T, N+1, 3); ``R`` (T, N+1, 3, 3).
    ``save`` / ``load`` (.npz, .h5) and ``plot`` come from :class:`softarm.recorded.Recorded`."""

    t: np.ndarray
    fields: dict[str, np.ndarray]
    kinetic_energy: np.ndarray
    elastic_energy: np.ndarray

    def _arrays(self) -> dict:
        return {"t": self.t, **self.fields, "kinetic_energy": self.kinetic_energy,
                "elastic_energy": self.elastic_energy}

    @classmethod
    def _from_arrays(cls, d: dict) -> Trajectory:
        d = dict(d)
        t, ke, ee = d.pop("t"), d.pop("kinetic_energy"), d.pop("elastic_energy")
        return cls(t=t, fields=d, kinetic_energy=ke, elastic_energy=ee)

    @property
    def tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Tip positions [m] (T, 3) and quaternions (w, x, y, z) (T, 4), if R was recorded."""
        return self.tip_position, quaternion_wxyz(self.fields["R"][:, -1])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[name]

    @property
    def tip_position(self) -> np.ndarray:
        """Tip position over time [m], shape (T, 3)."""
        return self.fields["p"][:, -1, :]


class Simulator:
    """A rod model plus its mutable workspace (state, history, loads).

    Parameters
    ----------
    rod : Rod
        The rod description.
    dt : float
        Time step [s].
    alpha : float
        BDF-alpha parameter in [-0.5, 0]: 0 is the dissertation's BDF2 (3.3), -0.5 the
        (energy-conserving) trapezoidal rule. The trapezoidal rule is only marginally stable
        with the RK4 stage histories (single shooting, RK4 segments): a spurious mode grows
        after seconds to tens of seconds (docs/cosserat.md). "auto" therefore runs the
        trapezoidal rule with collocation over all nodes: the staggered scheme (energy within
        1 % over 60 s, and bounded over 120 s, measured), or the box scheme
        (``solver="collocation_trapezoidal"``) when node terms are attached (within 1 % over
        60 s; on the soft arm a step failed at 94 s). alpha = -0.45 damps mildly instead.
    gravity : array (3,)
        Gravitational acceleration g [m/s^2], global frame.
    fluid_density : float
        rho_w of the surrounding fluid [kg/m^3] for buoyancy (3.22); 0 in air.
    drag : float or array (3,) or (3, 3)
        Square-law drag coefficient matrix C [kg/m^2] of (3.22) (a scalar means C I).
    tip_mass : float
        Point mass at the free end [kg].
    solver : str
        "auto" (default): the method of each step chosen from the shooting sensitivity
        exp(lambda L) (lambda from shear and bending at this dt, cpp/include/softarm/
        solver_choice.hpp): single shooting where lambda L <= 12, else ceil(lambda L / 3)
        shooting segments rounded up to a multiple of 4 (the SIMD lanes that integrate them
        side by side), down to one interval per segment (collocation over all nodes), with
        more segments after a failure; over all nodes where one RK4 interval is too long or the
        trapezoidal rule runs in time, the staggered scheme in arc length (the box scheme
        with attached node terms). With the inverse-dynamics tracking law on every node
        (it prescribes the wrench's derivative, so shooting is not stiff), single shooting. "shooting" (the dissertation's single shooting only),
        "multiple_shooting" (banded LU, ``segments`` fixed), "collocation" (``segments``
        fixed, default N), "collocation_trapezoidal" (the box scheme: the trapezoidal rule in
        arc length) or "collocation_staggered" (strains and wrenches at the interval
        midpoints, a momentum balance per node cell; no node terms). ``last_report`` says
        what was used ("arc_length_scheme": "rk4", "trapezoidal" or "staggered").
    segments : int
        Segments for "multiple_shooting" (0: about 5 intervals each, 2..8) or "collocation"
        (0: N, one RK4 interval per segment).
    tol : float
        Shooting tolerance on the scaled tip residual (force / (E I / L^2), moment / (E I / L)).
    jacobian : str
        Single shooting's Jacobian: "fresh" (default; a difference Jacobian at the first iterate
        of every step, integrated 4 guesses at a time, then Broyden updates: about one Newton
        iteration per step with the warm-start prediction) or "broyden" (Broyden updates kept
        across steps, refreshed after slow steps).
    max_substeps : int
        A step whose solve fails is retried in 2, 4, .. up to this many substeps of dt / k
        (default 8; 1 turns it off). ``last_report["substeps"]`` says how many were taken; the
        run then continues at dt. A step that fails even so raises ConvergenceError.
    """

    def __init__(self, rod: Rod, dt: float, alpha: float = 0.0, *, gravity=(0.0, 0.0, 0.0),
                 fluid_density: float = 0.0, drag=0.0, tip_mass: float = 0.0,
                 solver: str = "auto", segments: int = 0,
                 tol: float | None = None, max_iterations: int | None = None,
                 jacobian: str = "fresh", max_substeps: int = 8):
        if not isinstance(rod, Rod):
            raise TypeError(f"rod must be a softarm.Rod, got {type(rod).__name__}")
        for name, val in (("dt", dt), ("alpha", alpha)):
            if not np.isfinite(val):
                raise ValueError(f"{name} must be finite, got {val}")
        if dt <= 0:
            raise ValueError(f"dt must be a positive time step [s], got {dt}")
        if not -0.5 <= alpha <= 0.0:
            raise ValueError(f"alpha (BDF-alpha parameter) must be in [-0.5, 0], got {alpha}")
        self.rod = rod
        self.model = rod.model()
        if jacobian not in ("fresh", "broyden"):
            raise ValueError(f"jacobian must be 'fresh' or 'broyden', got {jacobian!r}")
        kw = {"solver": solver, "segments": int(segments), "jacobian": jacobian}
        if tol is not None:
            kw["tol"] = float(tol)
        if max_iterations is not None:
            kw["max_iterations"] = int(max_iterations)
        if isinstance(max_substeps, bool) or not isinstance(max_substeps, (int, np.integer)) \
                or max_substeps < 1:
            raise ValueError(f"max_substeps must be an integer >= 1 (1: off), got {max_substeps!r}")
        self._sim = core.Simulator(self.model, float(dt), float(alpha), **kw)
        self._sim.max_substeps = int(max_substeps)
        self._area0 = rod.area()
        self._terms: list = []
        self.gravity = gravity
        self.fluid_density = fluid_density
        self.drag = drag
        self.tip_mass = tip_mass

    # ----- parameters the caller may change between steps -------------------------------------
    @property
    def dt(self) -> float:
        return self._sim.dt

    @property
    def alpha(self) -> float:
        return self._sim.alpha

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._sim.time

    @property
    def gravity(self) -> np.ndarray:
        return np.asarray(self._sim.gravity)

    @gravity.setter
    def gravity(self, g) -> None:
        self._sim.gravity = _vec3("gravity", g)

    @property
    def fluid_density(self) -> float:
        return self._sim.fluid_density

    @fluid_density.setter
    def fluid_density(self, rho_w: float) -> None:
        self._sim.fluid_density = float(rho_w)

    @property
    def drag(self) -> np.ndarray:
        return np.asarray(self._sim.drag)

    @drag.setter
    def drag(self, C) -> None:
        C = np.asarray(C, dtype=float)
        if C.ndim == 0:
            C = C * np.eye(3)
        elif C.shape == (3,):
            C = np.diag(C)
        if C.shape != (3, 3) or not np.all(np.isfinite(C)):
            raise ValueError(f"drag must be a scalar, (3,) or (3, 3) finite array, got {C.shape}")
        # Square-law drag dissipates only if C is positive semidefinite: q.C q|q| >= 0 for all
        # q needs its symmetric part's eigenvalues >= 0 (a negative one injects energy).
        low = float(np.min(np.linalg.eigvalsh(0.5 * (C + C.T))))
        if low < 0:
            raise ValueError(f"drag must be >= 0 (a positive semidefinite C [kg/m^2]; negative drag "
                             f"injects energy), got smallest eigenvalue {low:g}")
        self._sim.drag = C

    @property
    def tip_mass(self) -> float:
        return self._sim.tip_mass

    @tip_mass.setter
    def tip_mass(self, mass: float) -> None:
        self._sim.tip_mass = float(mass)

    @property
    def tip_force(self) -> np.ndarray:
        """Force applied at the free end [N], global frame."""
        return np.asarray(self._sim.tip_force)

    @tip_force.setter
    def tip_force(self, f) -> None:
        self._sim.tip_force = _vec3("tip_force", f)

    @property
    def tip_moment(self) -> np.ndarray:
        """Moment applied at the free end [N m], global frame."""
        return np.asarray(self._sim.tip_moment)

    @tip_moment.setter
    def tip_moment(self, m) -> None:
        self._sim.tip_moment = _vec3("tip_moment", m)

    @property
    def tip_follower_force(self) -> np.ndarray:
        """Follower force at the free end [N] in the tip's local frame (it turns with the tip,
        as a distal actuator's would): adds R(L) F to n(L)."""
        return np.asarray(self._sim.tip_follower_force)

    @tip_follower_force.setter
    def tip_follower_force(self, f) -> None:
        self._sim.tip_follower_force = _vec3("tip_follower_force", f)

    @property
    def tip_follower_moment(self) -> np.ndarray:
        """Follower moment at the free end [N m] in the tip's local frame: adds R(L) M to m(L)."""
        return np.asarray(self._sim.tip_follower_moment)

    @tip_follower_moment.setter
    def tip_follower_moment(self, m) -> None:
        self._sim.tip_follower_moment = _vec3("tip_follower_moment", m)

    # ----- per-node terms --------------------------------------------------------------------
    def attach(self, term) -> None:
        """Keep ``term`` (a per-node law evaluated inside the arc-length integration, e.g. a
        :class:`softarm.control.TrackingController`) attached to this simulator for its
        lifetime: the C++ core holds a pointer to the term, so the Python object must live."""
        if term in self._terms:
            raise ValueError("this term is already attached")
        self._terms.append(term)

    @property
    def terms(self) -> tuple:
        """The attached per-node terms, in attachment order."""
        return tuple(self._terms)

    def set_distributed_load(self, force=None, moment=None) -> None:
        """Distributed external force [N/m] and moment [N m/m] per node, global frame.

        Each is an array (N+1, 3) or (3,) (the same at every node); None means zero.
        """
        f, l = self._rows("force", force), self._rows("moment", moment)
        self._sim.set_external(f, l)
        self._loads = (f, l)

    def _distributed_loads(self) -> tuple[np.ndarray, np.ndarray]:
        """The distributed force and moment last set through :meth:`set_distributed_load`."""
        nn = self.rod.n_nodes
        return getattr(self, "_loads", (np.zeros((nn, 3)), np.zeros((nn, 3))))

    def _rows(self, name: str, value) -> np.ndarray:
        nn = self.rod.n_nodes
        if value is None:
            return np.zeros((nn, 3))
        a = np.asarray(value, dtype=float)
        if a.shape == (3,):
            a = np.tile(a, (nn, 1))
        if a.shape != (nn, 3):
            raise ValueError(f"{name} must have shape (3,) or (N+1, 3) = ({nn}, 3), got {a.shape}")
        return np.ascontiguousarray(a)

    def set_area(self, area) -> None:
        """Set the current cross-section area per node [m^2], shape (N+1,) or scalar.

        The section keeps its shape: its dimensions scale with sqrt(A / A0) (used by the shear
        and extension references, (3.27)-(3.28)).
        """
        a = np.broadcast_to(np.asarray(area, dtype=float), (self.rod.n_nodes,))
        if not np.all(np.isfinite(a)) or np.any(a <= 0):
            raise ValueError("area must be positive and finite [m^2]")
        self._dim_scale = np.sqrt(a / self._area0)
        self._sim.set_dim_scale(self._dim_scale.tolist())

    # ----- stepping ---------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one time step. Raises ConvergenceError (state unchanged) if the solve fails."""
        self._sim.step()

    def solve_static(self, continuation_steps: int | None = None, *, check_stability: bool = True,
                     follow_unstable: bool = True, max_rotation: float = 0.3):
        """Stable static equilibrium under the current loads; the rod is then at rest.

        By default the loads are raised from zero in adaptive steps (no node turns by more than
        ``max_rotation`` [rad] per step), the result is checked to be a local energy minimum
        (smallest eigenvalue of the second variation), and an unstable branch is left along its
        unstable mode for a stable one (softarm/statics.py). ``continuation_steps=k`` gives k
        equal increments instead. Raises ConvergenceError if the continuation stalls.

        Returns
        -------
        softarm.statics.StaticResult
            ``stable``, ``eigenvalue`` [1/s^2], steps, iterations, ``min_clearance``.
        """
        from softarm.statics import solve_static

        return solve_static(self, continuation_steps, check_stability=check_stability,
                            follow_unstable=follow_unstable, max_rotation=max_rotation)

    def reset(self) -> None:
        """Back to the undeformed rod at rest at t = 0."""
        self._sim.reset(0.0)

    def run(self, duration: float | None = None, *, n_steps: int | None = None,
            record=("p", "R", "v", "u", "n", "m"), every: int = 1, progress: bool = False,
            callback=None) -> Trajectory:
        """Step for ``duration`` seconds (or ``n_steps`` steps) and record states.

        Parameters
        ----------
        record : sequence of str
            Fields to record, from p, R, v, u, q, w, n, m.
        every : int
            Record every k-th step (the initial state is always recorded).
        progress : bool
            Show a progress bar on stderr.
        callback : callable(sim) -> None, optional
            Called after every step (e.g. to change loads).
        """
        if (duration is None) == (n_steps is None):
            raise ValueError("give exactly one of duration [s] or n_steps")
        if n_steps is None:
            if not (np.isfinite(duration) and duration >= 0):
                raise ValueError(f"duration must be >= 0 [s], got {duration}")
            n_steps = round(duration / self.dt)
            # A duration must be a whole number of steps (up to rounding of the decimal values):
            # silently running to another time (3e-3 at dt = 2e-3 ran to 4e-3) misleads.
            if abs(n_steps * self.dt - duration) > 1e-9 * max(duration, self.dt):
                raise ValueError(
                    f"duration must be a multiple of dt = {self.dt:g} s, got {duration:g} s "
                    f"({duration / self.dt:.6g} steps); use duration={max(n_steps, 1) * self.dt:g} "
                    f"or n_steps=")
        if not isinstance(n_steps, (int, np.integer)) or n_steps < 0:
            raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
        if not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"every must be an integer >= 1, got {every!r}")
        unknown = set(record) - set(_FIELDS)
        if unknown:
            raise ValueError(f"cannot record {sorted(unknown)}; choose from {_FIELDS}")
        # A thin wrapper over the one loop (softarm.run): no controller, samples every k steps.
        from softarm.plant import Energies, NodeStates, SimulatedArm
        from softarm.plant import run as run_loop

        sensors = [NodeStates(k, name=k) for k in record] + [Energies()]
        arm = SimulatedArm.from_simulator(self, sensors=sensors)
        if callback is not None:
            arm.after_step_hooks.append(lambda: callback(self))
        chunks, rest = divmod(n_steps, every)
        period = every * self.dt
        res = run_loop(arm, None, None, duration=chunks * period, rate_hz=1.0 / period,
                       reset=False, progress=progress)
        if rest:
            arm.advance(self.time + rest * self.dt)

        def stacked(name):
            return np.concatenate([res.measurements[name], res.final_measurement[name][None]]) \
                if len(res.t) else res.final_measurement[name][None]

        energy = stacked("energy")
        return Trajectory(stacked("t"), {k: stacked(k) for k in record}, energy[:, 0], energy[:, 1])

    # ----- state ------------------------------------------------------------------------------
    p = property(lambda self: self._sim.p, doc="Node positions [m], (N+1, 3), global.")
    R = property(lambda self: self._sim.R, doc="Node orientations, (N+1, 3, 3).")
    v = property(lambda self: self._sim.v, doc="Linear strain v = R^T p_s, (N+1, 3), local.")
    u = property(lambda self: self._sim.u, doc="Curvature u [1/m], (N+1, 3), local.")
    q = property(lambda self: self._sim.q, doc="Velocity [m/s], (N+1, 3), local.")
    w = property(lambda self: self._sim.w, doc="Angular velocity [rad/s], (N+1, 3), local.")
    n = property(lambda self: self._sim.n, doc="Internal force [N], (N+1, 3), global.")
    m = property(lambda self: self._sim.m, doc="Internal moment [N m], (N+1, 3), global.")
    v_t = property(lambda self: self._sim.v_t, doc="dv/dt [1/s], (N+1, 3).")
    u_t = property(lambda self: self._sim.u_t, doc="du/dt [1/(m s)], (N+1, 3).")

    @property
    def tip_position(self) -> np.ndarray:
        """p(L) [m], shape (3,)."""
        return self._sim.p[-1]

    @property
    def tip_rotation(self) -> np.ndarray:
        """R(L), shape (3, 3)."""
        return self._sim.R[-1]

    @property
    def tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(p(L) [m] (3,), unit quaternion of R(L) (4,) in the package's order (w, x, y, z),
        w >= 0)."""
        return self.tip_position, quaternion_wxyz(self.tip_rotation)

    @property
    def kinetic_energy(self) -> float:
        """Kinetic energy [J] (rod and tip mass)."""
        return self._sim.kinetic_energy

    @property
    def elastic_energy(self) -> float:
        """Elastic energy [J] of shear, extension, bending and torsion."""
        return self._sim.elastic_energy

    @property
    def last_report(self) -> dict:
        """Solver report of the last step (a dict).

        converged, iterations (Newton), residual_evals (full-rod integrations), lane_passes,
        residual (scaled max-norm), flag, solver ("shooting", "multiple_shooting" or
        "collocation": what solved the step), segments (1 for single shooting, N for
        collocation over all nodes), sensitivity_exponent (the estimate lambda L "auto" chose
        from), substeps (1 unless the step was retried in substeps), jacobian_updates.
        """
        return self._sim.last_report

    @property
    def native(self):
        """The underlying C++ simulator, ``softarm._core.Simulator`` (for benchmarks and
        advanced use; "core" names the compiled module itself)."""
        return self._sim


def _vec3(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite 3-vector, got {value!r}")
    return a
