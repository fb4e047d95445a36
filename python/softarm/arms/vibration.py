"""Vibration tests of the hydrogel arm (Section 3.2.5) and the calibration of E and drag (E11).

Five cases: (1) the tip is pushed up and released; (2-5) a load of 0.122, 0.222, 0.325, 0.405 g
is put on the tip at rest. The camera tracks the tip marker; from each trace we take the
equilibrium (relative to the unloaded rest, as the camera was zeroed there), the period and the
logarithmic decrement, by fitting a damped sinusoid z_eq + A e^(-sigma t) cos(omega t + phi).

The model is the backbone rod of :mod:`softarm.arms.hydrogel_sva` in water (gravity, buoyancy,
square-law drag C I of (3.29)), the load a tip point mass. :func:`calibrate` fits E and/or the
drag coefficient C by least squares to any subset of the measured features and reports every
residual.

Units: SI inside; equilibria in mm where the key or name says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from softarm.arms.hydrogel_sva import backbone_rod, environment
from softarm.published import section
from softarm.simulator import Simulator


def published() -> dict:
    """Section 3.2.5's measurements (seed_values.json): tip_loads_g, equilibrium_x_mm, period_s,
    damping_coefficient_kg_m2, E_Pa."""
    return section("hydrogel_arm_ch3_2")["vibration_test"]


@dataclass(frozen=True)
class ArmModel:
    """Model settings of a vibration simulation.

    E [Pa]; drag C [kg/m^2]; tau structural damping time [s]; N intervals; dt step [s];
    release_force_n: upward tip force [N] held before the release of case 1;
    added_mass_density: extra inertia density [kg/m^3] for the water moved with the arm (added to
    rho and to the fluid density, so the weight in water is unchanged); 0 = none.
    """

    E: float
    drag: float
    tau: float = 0.0
    N: int = 16
    dt: float = 0.005
    release_force_n: float = 2.0e-3
    added_mass_density: float = 0.0

    def simulator(self, tip_mass: float = 0.0) -> Simulator:
        rod = backbone_rod(self.E, self.N, tau=self.tau)
        env = environment()
        if self.added_mass_density:
            rod = rod.with_(density=rod.density + self.added_mass_density)
            env["fluid_density"] += self.added_mass_density
        return Simulator(rod, dt=self.dt, drag=self.drag, tip_mass=tip_mass, **env)


def _solve_static(sim: Simulator) -> None:
    """Static solve with load continuation: adaptive first (equal steps from the straight rod
    find a folded shape of the very soft arm, E of a few kPa, or fail), then equal steps."""
    from softarm.simulator import ConvergenceError

    for steps in (None, 10, 40, 160):    # None: the adaptive continuation of softarm.statics
        try:
            sim.solve_static(continuation_steps=steps)
            return
        except ConvergenceError as e:
            err = e
    raise err


def _rest_z(sim: Simulator) -> float:
    _solve_static(sim)
    return float(sim.tip_position[2])


def static_equilibria_mm(model: ArmModel, loads_kg) -> np.ndarray:
    """Tip height shift [mm] under each tip load from the unloaded rest (statics), shape (k,)."""
    sim = model.simulator()
    z0 = _rest_z(sim)
    out = []
    for m in loads_kg:
        s = model.simulator(tip_mass=float(m))
        out.append(1e3 * (_rest_z(s) - z0))
    return np.array(out)


def simulate_case(model: ArmModel, load_kg: float, release: bool, duration: float = 6.0,
                  frame_rate: float = 30.0):
    """One vibration test: tip position [m] at camera frame times.

    Returns t (F,) [s] from the release / the load, tip (F, 2) = global (x, z) [m], and the
    unloaded rest tip (2,) [m].
    """
    sim = model.simulator()
    _solve_static(sim)
    rest = sim.tip_position[[0, 2]].copy()
    if release:
        sim.tip_force = (0.0, 0.0, model.release_force_n)
        _solve_static(sim)
        sim.tip_force = (0.0, 0.0, 0.0)
    else:
        sim.tip_mass = float(load_kg)
    every = max(1, int(round(1.0 / (frame_rate * model.dt))))
    tr = sim.run(duration, record=("p",), every=every)
    return tr.t - tr.t[0], tr.tip_position[:, [0, 2]], rest


def vibration_features(t, z_mm) -> dict:
    """Damped-sinusoid fit of a tip trace (heights [mm] at times [s], each (F,)).

    Returns equilibrium_mm, amplitude_mm, period_s, log_decrement, damping_ratio, rmse_mm.
    """
    t = np.asarray(t, dtype=float)
    z = np.asarray(z_mm, dtype=float)
    if t.shape != z.shape or len(t) < 8:
        raise ValueError("t and z_mm need the same shape and at least 8 samples")
    tail = z[3 * len(z) // 4:]
    zeq0 = float(np.mean(tail))
    d = z - zeq0
    spec = np.abs(np.fft.rfft(d * np.hanning(len(d))))
    freqs = np.fft.rfftfreq(len(d), t[1] - t[0])
    k = 1 + int(np.argmax(spec[1:]))
    best = None
    for w0 in 2 * np.pi * freqs[max(k - 1, 1):k + 2]:
        for phi in (0.0, np.pi / 2, np.pi, 3 * np.pi / 2):
            x0 = [zeq0, max(np.ptp(d) / 2, 1e-6), np.log(0.2), np.log(w0), phi]

            def res(x):
                return x[0] + x[1] * np.exp(-np.exp(x[2]) * t) * np.cos(np.exp(x[3]) * t + x[4]) - z

            r = least_squares(res, x0)
            if best is None or r.cost < best.cost:
                best = r
    zeq, amp, ls, lw, _ = best.x
    sigma, omega = np.exp(ls), np.exp(lw)
    # the decay of square-law drag is not exponential: the offset of the whole-record fit is
    # biased by the large early swings, so take the equilibrium from a refit of the second half
    late = t >= t[-1] / 2
    if late.sum() >= 8:
        tl, zl = t[late], z[late]
        r2 = least_squares(lambda x: x[0] + x[1] * np.exp(-np.exp(x[2]) * tl)
                           * np.cos(np.exp(x[3]) * tl + x[4]) - zl, best.x)
        zeq = r2.x[0]
    delta = 2 * np.pi * sigma / omega
    return {"equilibrium_mm": float(zeq), "amplitude_mm": float(abs(amp)),
            "period_s": float(2 * np.pi / omega), "log_decrement": float(delta),
            "damping_ratio": float(delta / np.sqrt(4 * np.pi**2 + delta**2)),
            "rmse_mm": float(np.sqrt(np.mean(best.fun**2)))}


def model_features(model: ArmModel, loads_kg, duration: float = 6.0, frame_rate: float = 30.0):
    """Features of every case from the model's tip trace (case 0 load = release case)."""
    out = []
    for i, m in enumerate(loads_kg):
        t, tip, rest = simulate_case(model, m, release=(i == 0 and m == 0), duration=duration,
                                     frame_rate=frame_rate)
        out.append(vibration_features(t, 1e3 * (tip[:, 1] - rest[1])))
    return out


@dataclass
class Calibration:
    """Result of :func:`calibrate`: the fitted model, the model's features per case, the residuals
    (model - measured) per term, and the cost."""

    model: ArmModel
    fitted: tuple[str, ...]
    equilibria_mm: np.ndarray
    period_s: float
    log_decrement: float
    residuals_mm: np.ndarray
    period_residual_s: float | None
    decrement_residual: float | None
    features: list = field(default_factory=list)
    success: bool = True


def calibrate(loads_kg, equilibria_mm=None, period_s=None, log_decrement=None, *,
              fit=("E",), start: ArmModel | None = None, period_case: int = -1,
              period_scale_s: float = 0.02, decrement_scale: float = 0.02,
              duration: float = 6.0, bounds_E=(1e3, 1e7), bounds_drag=(1e-4, 1e3),
              E_grid: int = 41) -> Calibration:
    """Least-squares fit of E and/or the drag coefficient to vibration-test features.

    Parameters
    ----------
    loads_kg : array (k,)
        Tip load of each case [kg] (0 for the release case).
    equilibria_mm : array (k,), optional
        Measured equilibrium shifts from the unloaded rest [mm] (residual weight 1 per mm).
    period_s, log_decrement : float, optional
        Measured period [s] and logarithmic decrement of case ``period_case`` (weights
        1/period_scale_s and 1/decrement_scale).
    fit : tuple of "E", "drag"
        Parameters to fit (the rest stay at ``start``'s values).
    start : ArmModel
        Initial guess and fixed values.
    E_grid : int
        When E is fitted, first evaluate the cost on this many log-spaced E values within
        ``bounds_E`` and start from the best (0: start from ``start.E``). The tip-load shift is
        not monotonic in E (a soft arm droops and puts the load on a shorter lever), so the
        equilibria alone can have two minima; :func:`cost_minima` lists them.
    """
    start = start or ArmModel(E=1e5, drag=published()["damping_coefficient_kg_m2"])
    fit = tuple(fit)
    if not fit or set(fit) - {"E", "drag"}:
        raise ValueError(f"fit must name 'E' and/or 'drag', got {fit}")
    if equilibria_mm is None and period_s is None and log_decrement is None:
        raise ValueError("give at least one of equilibria_mm, period_s, log_decrement")
    loads = np.asarray(loads_kg, dtype=float)
    eq = None if equilibria_mm is None else np.asarray(equilibria_mm, dtype=float)
    if eq is not None and eq.shape != loads.shape:
        raise ValueError(f"equilibria_mm must have shape {loads.shape}, got {eq.shape}")
    need_dyn = period_s is not None or log_decrement is not None
    lo = np.log([bounds_E[0] if k == "E" else bounds_drag[0] for k in fit])
    hi = np.log([bounds_E[1] if k == "E" else bounds_drag[1] for k in fit])

    def make(x) -> ArmModel:
        kw = {k: float(np.exp(v)) for k, v in zip(fit, x)}
        return ArmModel(**{**start.__dict__, **kw})

    def evaluate(model):
        eqm = static_equilibria_mm(model, loads) if eq is not None else np.full(len(loads), np.nan)
        feat = None
        if need_dyn:
            m = loads[period_case]
            t, tip, rest = simulate_case(model, m, release=(m == 0), duration=duration)
            feat = vibration_features(t, 1e3 * (tip[:, 1] - rest[1]))
        return eqm, feat

    def residual(x):
        eqm, feat = evaluate(make(x))
        r = []
        if eq is not None:
            r.extend(eqm - eq)
        if period_s is not None:
            r.append((feat["period_s"] - period_s) / period_scale_s)
        if log_decrement is not None:
            r.append((feat["log_decrement"] - log_decrement) / decrement_scale)
        return np.array(r)

    x0 = np.clip(np.log([getattr(start, k) for k in fit]), lo + 1e-9, hi - 1e-9)
    if "E" in fit and E_grid:
        # coarse start for E: on the equilibria alone when given (statics, cheap and free of
        # the drag still to be fitted), else on everything
        iE = fit.index("E")
        grid = np.linspace(lo[iE], hi[iE], int(E_grid))
        costs = []
        for g in grid:
            x = x0.copy()
            x[iE] = g
            if eq is not None:
                m = make(x)
                costs.append(_safe_cost(lambda _x, m=m: static_equilibria_mm(m, loads) - eq, x))
            else:
                costs.append(_safe_cost(residual, x))
        x0[iE] = grid[int(np.argmin(costs))]
    sol = least_squares(residual, x0, bounds=(lo, hi), diff_step=1e-3, x_scale=1.0)
    model = make(sol.x)
    eqm = static_equilibria_mm(model, loads)
    t, tip, rest = simulate_case(model, loads[period_case], release=(loads[period_case] == 0),
                                 duration=duration)
    feat = vibration_features(t, 1e3 * (tip[:, 1] - rest[1]))
    return Calibration(
        model, fit, eqm, feat["period_s"], feat["log_decrement"],
        (eqm - eq) if eq is not None else np.full(len(loads), np.nan),
        None if period_s is None else feat["period_s"] - period_s,
        None if log_decrement is None else feat["log_decrement"] - log_decrement,
        [feat], bool(sol.success))


def _safe_cost(residual, x) -> float:
    from softarm.simulator import ConvergenceError

    try:
        return float(np.sum(residual(x) ** 2))
    except ConvergenceError:
        return np.inf


def cost_minima(loads_kg, equilibria_mm, model: ArmModel, E_values) -> list[dict]:
    """Equilibrium misfit over E (statics only): rms residual [mm] per E value and the local
    minima, for the E11 analysis. Returns records {"E_pa", "rms_mm", "local_minimum"}."""
    eq = np.asarray(equilibria_mm, dtype=float)
    rows = []
    for E in E_values:
        try:
            r = static_equilibria_mm(ArmModel(**{**model.__dict__, "E": float(E)}), loads_kg) - eq
            rows.append({"E_pa": float(E), "rms_mm": float(np.sqrt(np.mean(r**2)))})
        except Exception:  # noqa: BLE001  (a failed static solve: no value)
            rows.append({"E_pa": float(E), "rms_mm": float("nan")})
    v = np.array([r["rms_mm"] for r in rows])
    for i, r in enumerate(rows):
        r["local_minimum"] = bool(0 < i < len(v) - 1 and v[i] <= v[i - 1] and v[i] <= v[i + 1])
    return rows


def loads_kg() -> np.ndarray:
    """The five cases' tip loads [kg] (case 1: 0, the release)."""
    return 1e-3 * np.asarray(published()["tip_loads_g"], dtype=float)


def side_camera_calibration(mm_per_px: float = 0.1, clamp_px=(60.0, 120.0)):
    """Image scale of the side camera: ``mm_per_px`` along both axes, the clamp at ``clamp_px``
    (image x = global x, image y down = -global z)."""
    from softarm.hardware.drivers.camera import Calibration as CamCal

    return CamCal(mm_per_px * 1e-3, mm_per_px * 1e-3, tuple(clamp_px))


def camera_trace(tip_xz_m, calibration=None, marker_radius_m: float = 1.0e-3,
                 noise: float = 2.0, seed: int = 0, timeout_s: float = 10.0) -> np.ndarray:
    """Track a tip path through the camera driver: each tip position (F, 2) = global (x, z) [m]
    is rendered as a frame (dark marker on white, grey-level noise ``noise``), served as MJPEG
    by the simulated camera on loopback and read back by ``CameraTracker``.

    Returns the tracked (x, z) [m], shape (F, 2) (NaN where the marker was not found).
    """
    from softarm.hardware.drivers.camera import CameraTracker
    from softarm.hardware.sim.camera_sim import SimCamera, render_marker

    cal = calibration or side_camera_calibration()
    tip = np.asarray(tip_xz_m, dtype=float)

    def frame(k, _t):
        x, z = tip[min(k, len(tip) - 1)]
        return render_marker((x, -z), cal, radius_m=marker_radius_m, noise=noise, seed=seed + k)

    out = np.full((len(tip), 2), np.nan)
    # serve as fast as the client reads: virtual time is the frame index
    with SimCamera(frame, fps=1000.0, max_frames=len(tip)) as cam, \
            CameraTracker(cam.url, cal, timeout_s=timeout_s) as trk:
        for k in range(len(tip)):
            xy = trk.read()
            if xy is not None:
                out[k] = (xy[0], -xy[1])
    return out
