"""Known-answer cases for the Cosserat solver (shared/DESIGN.md section 7).

Each case builds a rod, solves it, and returns rows ``{case, expected, computed, rel_error,
tolerance, pass}``. The expected values are closed-form solutions or published tables that we did
not compute: the inextensible elastica under a tip load (Bisshopp and Drucker's table), the
circular arc under a tip moment, Saint-Venant torsion, Hooke tension, Euler-Bernoulli cantilever
frequencies, energy behaviour of the time integrators, and the order of RK4 in arc length.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from softarm.energy_descent import minimize_energy
from softarm.rod import Rod
from softarm.simulator import ConvergenceError, Simulator

# Tip deflection / L of the inextensible elastica under a perpendicular dead tip load,
# alpha = P L^2 / (E I) (shared/DESIGN.md section 7).
ELASTICA_DEFLECTION = {1.0: 0.30172, 2.0: 0.49346, 3.0: 0.60325, 5.0: 0.71379, 10.0: 0.81061}
ELASTICA_SHORTENING = {1.0: 0.05643, 10.0: 0.55500}
ELASTICA_TIP_ANGLE_DEG = {1.0: 26.43, 10.0: 81.95}
BETA_L = (1.8751, 4.6941, 7.8548, 10.9955)  # cantilever eigenvalues beta_n L


@dataclass
class Row:
    case: str
    expected: float
    computed: float
    tolerance: float  # allowed relative error
    below: bool = False  # if True the case is a bound: pass when computed < expected

    def record(self) -> dict:
        if self.below:
            rel = max(0.0, self.computed - self.expected) / abs(self.expected)
            ok = self.computed < self.expected
        else:
            rel = abs(self.computed - self.expected) / abs(self.expected)
            ok = rel <= self.tolerance
        return {"case": self.case, "expected": self.expected, "computed": self.computed,
                "rel_error": rel, "tolerance": self.tolerance, "pass": bool(ok)}


def slender_rod(N: int = 40, L: float = 1.0, r: float = 0.005, E: float = 1e7) -> Rod:
    """A slender circular rod (r/L = 0.005), Poisson 0.5."""
    return Rod(length=L, N=N, radius=r, E=E, density=1000.0)


def _static(rod: Rod, steps: int = 1, **loads) -> Simulator:
    sim = Simulator(rod, dt=1e-3)
    for k, v in loads.items():
        setattr(sim, k, v)
    sim.solve_static(steps)
    return sim


def _EI(rod: Rod) -> float:
    r = float(np.asarray(rod.radius).ravel()[0])
    return rod.E * np.pi * r**4 / 4


def elastica_cases(N: int = 40) -> list[Row]:
    """Large-deflection cantilever under a tip load: deflection, shortening, tip angle."""
    rod = slender_rod(N)
    EI, L = _EI(rod), rod.length
    rows = []
    for alpha, expected in ELASTICA_DEFLECTION.items():
        P = alpha * EI / L**2
        sim = _static(rod, steps=max(2, int(2 * alpha)), tip_force=(P, 0.0, 0.0))
        tip = sim.tip_position
        rows.append(Row(f"elastica alpha={alpha:g} tip deflection/L", expected, tip[0] / L, 5e-3))
        if alpha in ELASTICA_SHORTENING:
            rows.append(Row(f"elastica alpha={alpha:g} axial shortening/L",
                            ELASTICA_SHORTENING[alpha], 1 - tip[2] / L, 5e-3))
            t = sim.tip_rotation[:, 2]
            rows.append(Row(f"elastica alpha={alpha:g} tip angle [deg]",
                            ELASTICA_TIP_ANGLE_DEG[alpha], np.degrees(np.arctan2(t[0], t[2])), 5e-3))
    return rows


def tip_moment_case(N: int = 40, turns: float = 0.25) -> list[Row]:
    """Pure tip moment: a circular arc of curvature M / (E I)."""
    rod = slender_rod(N)
    EI, L = _EI(rod), rod.length
    M = turns * 2 * np.pi * EI / L
    sim = _static(rod, steps=4, tip_moment=(0.0, M, 0.0))
    k = M / EI
    tip = sim.tip_position
    return [Row(f"tip moment ({turns:g} circle) tip x", (1 - np.cos(k * L)) / k, tip[0], 1e-3),
            Row(f"tip moment ({turns:g} circle) tip z", np.sin(k * L) / k, tip[2], 1e-3)]


def torsion_tension_cases(N: int = 40) -> list[Row]:
    """Torsion phi = T L / (G J) and tension dL = F L / (E A)."""
    rod = slender_rod(N)
    r, L = 0.005, rod.length
    G, A, J = rod.shear_modulus, np.pi * r**2, np.pi * r**4 / 2
    T = 0.5 * G * J / L  # 0.5 rad of twist
    sim = _static(rod, tip_moment=(0.0, 0.0, T))
    R = sim.tip_rotation
    phi = np.arctan2(R[1, 0], R[0, 0])
    F = 1e-3 * rod.E * A  # 0.1 % strain
    sim2 = _static(rod, tip_force=(0.0, 0.0, F))
    return [Row("torsion tip angle [rad]", T * L / (G * J), phi, 1e-3),
            Row("tension elongation [m]", F * L / (rod.E * A), sim2.tip_position[2] - L, 1e-3)]


def timoshenko_kappa_circle(nu: float) -> float:
    """Timoshenko's (1922) shear coefficient of a solid circle, 6 (1+nu)^2 / (7 + 12 nu + 4 nu^2).

    Written out here, apart from the rod model, so the shear cases test the model's value.
    """
    return 6 * (1 + nu) ** 2 / (7 + 12 * nu + 4 * nu**2)


def shear_deflection_case(N: int = 40) -> list[Row]:
    """Small tip load on a stubby rod: Timoshenko deflection P L^3/(3EI) + P L/(kappa G A)."""
    r, L, nu = 0.05, 0.5, 0.5
    rod = Rod(length=L, N=N, radius=r, E=1e7, density=1000.0, poisson=nu)
    EI, GA = _EI(rod), rod.E / (2 * (1 + nu)) * np.pi * r**2
    P = 1e-4 * 3 * EI / L**3
    sim = _static(rod, tip_force=(P, 0.0, 0.0))
    expected = P * L**3 / (3 * EI) + P * L / (timoshenko_kappa_circle(nu) * GA)
    return [Row("small tip load with shear, tip deflection [m]", expected, sim.tip_position[0], 5e-3)]


# PyElastica's Timoshenko beam example (examples/TimoshenkoBeamCase): L 3 m, r 0.25 m, E 1e6 Pa,
# G 1e4 Pa, 15 N end force; its analytic tip deflection (Timoshenko theory with PyElastica's
# kappa = 27/28) is -0.06777 m.
PYELASTICA_TIMOSHENKO_TIP_M = -0.06777


def timoshenko_cantilever_cases(N: int = 100) -> list[Row]:
    """PyElastica's Timoshenko cantilever: tip deflection against Timoshenko beam theory,
    delta = P L^3 / (3 E I) + P L / (kappa G A), kappa from Timoshenko's formula at nu = 0.5,
    and against PyElastica's value. E / (2 G) - 1 = 49 lies outside the isotropic range (the
    example's G is chosen to make shear visible); the rod's default clamps nu to 0.5."""
    L, r, E, G, P, nu = 3.0, 0.25, 1e6, 1e4, 15.0, 0.5
    rod = Rod(length=L, N=N, radius=r, E=E, G=G, poisson=nu, density=5000.0)
    A, I = np.pi * r**2, np.pi * r**4 / 4
    sim = _static(rod, tip_force=(-P, 0.0, 0.0))
    theory = -(P * L**3 / (3 * E * I) + P * L / (timoshenko_kappa_circle(nu) * G * A))
    tip = float(sim.tip_position[0])
    return [Row("timoshenko_cantilever tip deflection [m] (Timoshenko theory)", theory, tip, 5e-3),
            Row("timoshenko_cantilever tip deflection [m] (PyElastica analytic)",
                PYELASTICA_TIMOSHENKO_TIP_M, tip, 5e-3)]


def column(N: int = 40) -> tuple[Rod, float, float]:
    """The slender rod along +z and its E I, Euler load P_cr = pi^2 E I / (4 L^2) [N]."""
    rod = slender_rod(N)
    EI = _EI(rod)
    return rod, EI, np.pi**2 * EI / (4 * rod.length**2)


def buckling_load(N: int = 40) -> float:
    """Compressive tip load [N] where the straight column's smallest second-variation
    eigenvalue crosses zero (bisection by Brent's method on the stability check)."""
    from scipy.optimize import brentq

    rod, _, pcr = column(N)
    sim = Simulator(rod, dt=1e-3)

    def eig(P):
        sim.tip_force = (0.0, 0.0, -P)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return sim.solve_static(follow_unstable=False).eigenvalue

    # Bracket from the unloaded rod (stable) to twice the formula's value.
    return brentq(eig, 0.5 * pcr, 2.0 * pcr, xtol=1e-8 * pcr)


def elastica_column_tip(P: float, EI: float, L: float) -> tuple[float, float]:
    """Post-buckled clamped-free column under a dead compressive end load P: (lateral, axial)
    tip position [m] from the elliptic integrals, K(k) = sqrt(P / EI) L, lateral 2 k / lambda,
    axial (2 E(k) - K(k)) / lambda with lambda = sqrt(P / EI), k = sin(tip angle / 2)."""
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk

    lam = np.sqrt(P / EI)
    m = brentq(lambda m: ellipk(m) - lam * L, 0.0, 1.0 - 1e-16)
    return 2 * np.sqrt(m) / lam, (2 * ellipe(m) - ellipk(m)) / lam


def buckling_cases(N: int = 40, factors=(1.5, 3.0)) -> list[Row]:
    """Euler load from the stability check; post-buckled tips from the default solve_static()."""
    rod, EI, pcr = column(N)
    rows = [Row("euler_buckling load / (pi^2 E I / (4 L^2))", 1.0, buckling_load(N) / pcr, 5e-3)]
    for f in factors:
        sim = Simulator(rod, dt=1e-3)
        sim.tip_force = (0.0, 0.0, -f * pcr)
        res = sim.solve_static()
        lateral, axial = elastica_column_tip(f * pcr, EI, rod.length)
        tip = sim.tip_position
        rows += [Row(f"post_buckling {f:g} x Euler: lateral tip / L", lateral / rod.length,
                     float(np.hypot(tip[0], tip[1])) / rod.length, 5e-3),
                 Row(f"post_buckling {f:g} x Euler: axial tip / L", axial / rod.length,
                     float(tip[2]) / rod.length, 5e-3),
                 Row(f"post_buckling {f:g} x Euler: stable (1 = yes)", 1.0, float(bool(res.stable)), 0.0)]
    return rows


def lateral_torsional_buckling_case(N: int = 40) -> list[Row]:
    """A horizontal strip (0.3 m x 20 mm x 2 mm, E 1 MPa, nu 0.5) under its weight, loaded in
    its stiff plane: the gravity at which the stability check's eigenvalue crosses zero against
    the classical cantilever value (q L^3)_cr = 12.85 sqrt(E I_weak G J) (uniform load at the
    centroid, Timoshenko and Gere), raised by 1 / sqrt((1 - I_weak / I_strong)
    (1 - G J / (E I_strong))) for the in-plane deflection before buckling (Trahair)."""
    from scipy.optimize import brentq

    from softarm.presets import horizontal_base

    L, b, h, E, rho, nu = 0.3, 0.02, 0.002, 1e6, 1000.0, 0.5
    rod = Rod(length=L, N=N, width=b, height=h, E=E, density=rho, poisson=nu,
              base_rotation=horizontal_base())
    G = E / (2 * (1 + nu))
    I_weak, I_strong = b * h**3 / 12, h * b**3 / 12
    J = b * h**3 * (1 / 3 - 0.21 * (h / b) * (1 - (h / b) ** 4 / 12))  # Saint-Venant, thin rectangle
    q_cr = 12.85 * np.sqrt(E * I_weak * G * J) / L**3
    q_cr /= np.sqrt((1 - I_weak / I_strong) * (1 - G * J / (E * I_strong)))
    g_cr = q_cr / (rho * b * h)
    sim = Simulator(rod, dt=1e-3)

    def eig(g):
        sim.gravity = (0.0, 0.0, -g)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return sim.solve_static(follow_unstable=False).eigenvalue

    g = brentq(eig, 0.7 * g_cr, 1.3 * g_cr, xtol=1e-6 * g_cr)
    return [Row("lateral_torsional_buckling gravity / classical value", 1.0, g / g_cr, 1e-2)]


def hanging_soft_arm(N: int = 40, E: float = 1e4) -> Rod:
    """The soft arm of issue 10: L 0.2 m, r 1 cm, E 10 kPa, rho 1000 kg/m^3, clamped
    horizontally under gravity (gravity number rho g A L^3 / (E I) = 314)."""
    return Rod(length=0.2, N=N, radius=0.01, E=E, density=1000.0, base_rotation=_horizontal())


def _horizontal() -> np.ndarray:
    from softarm.presets import horizontal_base

    return horizontal_base()


def _potential_energy(sim: Simulator) -> float:
    """Elastic energy plus the potential of gravity [J] (trapezoidal weights over the nodes)."""
    rod = sim.rod
    w = np.full(rod.N + 1, rod.length / rod.N)
    w[[0, -1]] *= 0.5
    return float(sim.elastic_energy - np.sum(w * rod.density * rod.area() * (sim.p @ sim.gravity)))


def soft_arm_static_cases(N: int = 40) -> list[Row]:
    """The hanging soft arm from the default solve_static(): stable, not self-intersecting,
    lower in energy than the full-load single step's equilibrium, and at the tip of the energy
    minimum that damped-Newton descent on the discrete energy reaches from the straight rod."""
    g = (0.0, 0.0, -9.81)
    sim = Simulator(hanging_soft_arm(N), dt=1e-3, gravity=g)
    res = sim.solve_static()
    rows = [Row("soft_arm_hanging stable (1 = yes)", 1.0, float(bool(res.stable)), 0.0),
            Row("soft_arm_hanging self-clearance (bound: > 1)", -1.0, -res.min_clearance, 0.0,
                below=True)]
    one = Simulator(hanging_soft_arm(N), dt=1e-3, gravity=g)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            one.solve_static(1, check_stability=False)
        e1 = _potential_energy(one)
        rows.append(Row("soft_arm_hanging 1 + (energy - single-step equilibrium's) / |that| (bound: < 1)",
                        1.0, 1.0 + (_potential_energy(sim) - e1) / abs(e1), 0.0, below=True))
    except ConvergenceError:
        pass  # the single full-load step found nothing to compare with
    # Independent: descent on the discrete energy from the straight rod (energy_descent.py).
    p_min, _, _ = minimize_energy(sim)
    err = float(np.linalg.norm(sim.tip_position - p_min[-1])) / sim.rod.length
    rows.append(Row("soft_arm_hanging tip distance to the energy-descent minimum / L + 1", 1.0,
                    1.0 + err, 5e-3))
    return rows


def _fit_frequencies(t: np.ndarray, y: np.ndarray, guesses: list[float]) -> list[float]:
    """Least-squares fit of sum_k a_k cos(w_k t) + b_k sin(w_k t) + c; returns f_k [Hz]."""
    def model(x):
        out = np.full_like(t, x[-1])
        for k in range(len(guesses)):
            w, a, b = x[3 * k: 3 * k + 3]
            out += a * np.cos(w * t) + b * np.sin(w * t)
        return out
    x0 = []
    for f in guesses:
        x0 += [2 * np.pi * f, 0.0, 0.0]
    x0.append(float(np.mean(y)))
    # Linear amplitudes first for the guessed frequencies, then the full nonlinear fit.
    cols = [np.ones_like(t)]
    for f in guesses:
        cols += [np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)]
    coef = np.linalg.lstsq(np.stack(cols, 1), y, rcond=None)[0]
    for k in range(len(guesses)):
        x0[3 * k + 1], x0[3 * k + 2] = coef[1 + 2 * k], coef[2 + 2 * k]
    x0[-1] = coef[0]
    sol = least_squares(lambda x: model(x) - y, np.array(x0), x_scale="jac")
    return [sol.x[3 * k] / (2 * np.pi) for k in range(len(guesses))]


def _spectral_peaks(t: np.ndarray, y: np.ndarray, n: int) -> list[float]:
    dt = t[1] - t[0]
    yw = (y - y.mean()) * np.hanning(len(y))
    spec = np.abs(np.fft.rfft(yw, 16 * len(y)))
    freqs = np.fft.rfftfreq(16 * len(y), dt)
    peaks = [i for i in range(1, len(spec) - 1) if spec[i] > spec[i - 1] and spec[i] >= spec[i + 1]]
    peaks.sort(key=lambda i: -spec[i])
    return sorted(freqs[i] for i in peaks[:n])


def _release(sim: Simulator, force, distributed, ramp: float):
    """Callback that removes static loads with a smooth cosine ramp over ``ramp`` seconds.

    A sudden release would also excite the rod's stiff axial and shear modes, which the
    trapezoidal rule never damps; a ramp much slower than those modes leaves them quiet.
    """
    force = np.asarray(force, float)
    def cb(s: Simulator):  # sets the load of the next step, solved at s.time + dt
        lam = 0.5 * (1 + np.cos(np.pi * min((s.time + s.dt) / ramp, 1.0)))
        s.tip_force = lam * force
        if distributed is not None:
            s.set_distributed_load(force=lam * distributed)
    lam0 = 0.5 * (1 + np.cos(np.pi * min(sim.dt / ramp, 1.0)))
    sim.tip_force = lam0 * force
    if distributed is not None:
        sim.set_distributed_load(force=lam0 * distributed)
    return cb


def trapezoidal_frequency(f_hz: float, dt: float) -> float:
    """Frequency [Hz] that the trapezoidal rule shows for a linear mode of frequency f_hz.

    The rule maps s = i w to the unit circle with tan(w_d dt / 2) = w dt / 2 exactly.
    """
    w = 2 * np.pi * f_hz
    return (2 / dt) * np.arctan(w * dt / 2) / (2 * np.pi)


def _cantilever_frequencies(N: int, dt: float, duration: float) -> tuple[list[float], list[float]]:
    """Euler-Bernoulli and measured first two bending frequencies [Hz] of the released steel
    cantilever, trapezoidal rule (see cantilever_frequency_cases)."""
    r, L, E, rho = 1e-3, 0.5, 200e9, 8000.0
    rod = Rod(length=L, N=N, radius=r, E=E, poisson=0.3, density=rho)
    sim = Simulator(rod, dt=dt, alpha=-0.5)
    EI, rhoA = E * np.pi * r**4 / 4, rho * np.pi * r**2
    P = 0.02 * 3 * EI / L**2  # tip deflection about 2% of L: linear regime
    outer = np.zeros((N + 1, 3))
    outer[N // 2:, 0] = -1.6 * P / L
    sim.tip_force = (P, 0.0, 0.0)
    sim.set_distributed_load(force=outer)
    sim.solve_static()
    ramp = 0.01
    traj = sim.run(duration=duration, record=("p",),
                   callback=_release(sim, (P, 0.0, 0.0), outer, ramp))
    keep = traj.t > ramp
    t, x = traj.t[keep], traj.tip_position[keep, 0]
    f_eb = [(b**2) / (2 * np.pi * L**2) * np.sqrt(EI / rhoA) for b in BETA_L[:2]]
    return f_eb, _fit_frequencies(t, x, _spectral_peaks(t, x, 2))


def cantilever_frequency_cases(N: int = 40, dt: float = 2e-3, duration: float = 1.2) -> list[Row]:
    """First two bending frequencies of the steel cantilever against Euler-Bernoulli.

    The rod is deflected statically by a tip force and an opposite load on its outer half (so
    both modes are present), released over 10 ms, and the tip motion is fitted by two
    sinusoids. Integrated with the trapezoidal rule (alpha = -0.5, no numerical damping), whose
    frequency shift is known exactly, tan(w_d dt / 2) = w dt / 2: at N = 40, dt = 2 ms the
    expected value is the Euler-Bernoulli frequency seen through that rule (mode 2 shifts 1.6 %).
    The raw comparison of both modes runs at dt / 2 = 1 ms, where the rule shifts mode 2 by
    0.4 % (multiple shooting converges the steps there; docs/cosserat.md).
    """
    f_eb, f = _cantilever_frequencies(N, dt, duration)
    rows = []
    for k in range(2):
        rows.append(Row(f"cantilever bending mode {k + 1} [Hz] (EB through trapezoidal, dt={dt:g})",
                        trapezoidal_frequency(f_eb[k], dt), f[k], 5e-3))
    rows.append(Row(f"cantilever bending mode 1 [Hz] (EB, raw, dt={dt:g})", f_eb[0], f[0], 5e-3))
    f_eb, f = _cantilever_frequencies(N, dt / 2, duration)
    for k in range(2):
        rows.append(Row(f"cantilever bending mode {k + 1} [Hz] (EB, raw, dt={dt / 2:g})",
                        f_eb[k], f[k], 5e-3))
    return rows


def energy_history(alpha: float, tau: float, duration: float = 0.8, dt: float = 2e-3,
                   N: int = 40, ramp: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] after the release and total (kinetic + elastic) energy [J], shapes (T,).

    A steel rod bent by a tip load (alpha = P L^2 / EI = 0.1, tip deflection 3 % of L) is released over
    ``ramp`` seconds; after that no external force acts, so the energy must stay constant
    (undamped, trapezoidal) or fall (damped).
    """
    rod = Rod(length=0.5, N=N, radius=1e-3, E=200e9, poisson=0.3, density=8000.0, tau=tau)
    sim = Simulator(rod, dt=dt, alpha=alpha)
    EI = 200e9 * np.pi * 1e-12 / 4
    P = (0.1 * EI / 0.25, 0.0, 0.0)
    sim.tip_force = P
    sim.solve_static()
    traj = sim.run(duration=duration, record=(), callback=_release(sim, P, None, ramp))
    keep = traj.t >= ramp - 1e-12
    return traj.t[keep], (traj.kinetic_energy + traj.elastic_energy)[keep]


def energy_cases() -> list[Row]:
    """Trapezoidal rule (alpha = -0.5, undamped) conserves energy; BDF2 with damping decays."""
    _, e_trap = energy_history(-0.5, 0.0)
    drift = float(np.max(np.abs(e_trap - e_trap[0])) / e_trap[0])
    _, e_bdf = energy_history(0.0, 2e-3)
    rise = float(max(np.max(np.diff(e_bdf)) / e_bdf[0], 0.0))
    return [Row("energy, alpha=-0.5 undamped: max |E(t) - E(0)| / E(0) + 1", 1.0, 1.0 + drift, 1e-3),
            Row("energy, BDF2 damped: largest rise between steps / E(0) + 1", 1.0, 1.0 + rise, 1e-12),
            Row("energy, BDF2 damped: E(end) / E(0) (bound: < 1)", 1.0,
                float(e_bdf[-1] / e_bdf[0]), 0.0, below=True)]


def convergence_order(Ns=(5, 10, 20, 40)) -> tuple[float, list[float]]:
    """Observed order of the static error in N (tip moment, half circle); (order, errors)."""
    errs = []
    for N in Ns:
        rod = slender_rod(N)
        EI, L = _EI(rod), rod.length
        M = 0.5 * 2 * np.pi * EI / L
        sim = _static(rod, steps=6, tip_moment=(0.0, M, 0.0))
        k = M / EI
        exact = np.array([(1 - np.cos(k * L)) / k, 0.0, np.sin(k * L) / k])
        errs.append(float(np.linalg.norm(sim.tip_position - exact)))
    slopes = np.diff(np.log(errs)) / np.diff(np.log(1.0 / np.asarray(Ns, float)))
    return float(slopes[-1]), errs


def convergence_cases() -> list[Row]:
    order, _ = convergence_order()
    return [Row("RK4 static error order in N (tip moment)", 4.0, order, 0.1)]


# Rows that fail today, each with the reason; `softarm validate` still reports them as failures
# (pass false, exit status 1). tests/test_cli.py asserts that exactly these rows fail, so a fix
# that makes one pass has to remove it here, and a new failure is not absorbed. Empty since the
# staggered arc-length scheme: the rows at N = 20, dt = 0.5 ms, gravity number 1000 (where the
# box scheme's period-2 mode grew until a step failed) and N = 40, dt = 50 ms in water pass.
KNOWN_FAILURES: dict[str, str] = {}


def all_cases(quick: bool = False) -> list[dict]:
    """Run every case; ``quick`` skips the frequency run (the slowest)."""
    rows = (elastica_cases() + tip_moment_case() + torsion_tension_cases() + shear_deflection_case()
            + timoshenko_cantilever_cases() + buckling_cases() + lateral_torsional_buckling_case()
            + soft_arm_static_cases()
            + energy_cases() + convergence_cases())
    if not quick:
        rows += cantilever_frequency_cases()
    # Soft arms (issue 10; block at the end of this file): the convergence grid and the
    # undamped energy runs, 60 s (5 s with quick).
    return ([r.record() for r in rows] + soft_arm_grid_records(quick)
            + soft_arm_energy_records(5.0 if quick else 60.0))


# ----- soft arms at control-rate steps (issue 10, items 1 and 5; solver owner) ---------------
# Rows whose case names start with "soft_arm_": the convergence grid of the boundary-value
# solve, and the long undamped energy runs. Each grid row records whether every step of the
# run converged (computed = steps completed, expected = steps asked for), with the largest and
# mean Newton iteration counts, what solver="auto" picked, and the substeps it needed.

SOFT_ARM_LENGTH = 0.2   # [m]
SOFT_ARM_RADIUS = 0.01  # [m]
SOFT_ARM_DENSITY = 1100.0  # [kg/m^3], a silicone or hydrogel; heavier than water
SOFT_ARM_DAMPING_TIME = 0.01  # [s] for the damped scheme (B = tau K, (3.9))
WATER_DENSITY = 1000.0


def soft_arm(N: int, gravity_number: float, in_water: bool = False, tau: float = 0.0) -> Rod:
    """The soft test arm of issue 10: L 0.2 m, r 1 cm, clamped horizontally (local z along +x).

    E is set by the gravity number Gamma = (rho - rho_w) g A L^3 / (E I), with the weight net
    of buoyancy: Gamma 1000 in air is E = 3.4 kPa, Gamma 10 is 345 kPa, Gamma 0.1 is 34.5 MPa.
    """
    net = SOFT_ARM_DENSITY - (WATER_DENSITY if in_water else 0.0)
    A = np.pi * SOFT_ARM_RADIUS**2
    I = np.pi * SOFT_ARM_RADIUS**4 / 4
    E = net * 9.81 * A * SOFT_ARM_LENGTH**3 / (gravity_number * I)
    horizontal = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    return Rod(length=SOFT_ARM_LENGTH, N=N, E=E, density=SOFT_ARM_DENSITY, radius=SOFT_ARM_RADIUS,
               tau=tau, base_rotation=horizontal)


SOFT_ARM_SCHEMES = {"bdf2": (0.0, 0.0), "trapezoidal": (-0.5, 0.0), "damped": (0.0, SOFT_ARM_DAMPING_TIME)}


def soft_arm_run(N: int, dt: float, scheme: str, gravity_number: float, in_water: bool,
                 start: str, duration: float) -> dict:
    """One released soft arm under gravity with solver="auto"; a flat record of the run.

    start "straight": released from the straight horizontal rod; "bent": from the static arc
    of a tip moment (a quarter circle curling up, without gravity), the moment removed and
    gravity switched on at t = 0. In water: buoyancy and the square-law drag of (3.22) with
    the hydrogel arm's coefficient (Section 3.2.5).
    """
    from softarm import presets  # the drag coefficient; presets imports Rod only
    alpha, tau = SOFT_ARM_SCHEMES[scheme]
    rod = soft_arm(N, gravity_number, in_water, tau)
    sim = Simulator(rod, dt=dt, alpha=alpha, solver="auto",
                    fluid_density=WATER_DENSITY if in_water else 0.0,
                    drag=presets.hydrogel_drag_coefficient() if in_water else 0.0)
    if start == "bent":
        EI = rod.E * np.pi * SOFT_ARM_RADIUS**4 / 4
        sim.tip_moment = (0.0, -0.5 * np.pi * EI / SOFT_ARM_LENGTH, 0.0)
        sim.solve_static(4)
        sim.tip_moment = (0.0, 0.0, 0.0)
    elif start != "straight":
        raise ValueError(f"start must be 'straight' or 'bent', got {start!r}")
    sim.gravity = (0.0, 0.0, -9.81)
    n_steps = int(round(duration / dt))
    iters, solvers, segments, substeps, done = [], set(), [], [], 0
    error = ""
    try:
        for _ in range(n_steps):
            sim.step()
            rep = sim.last_report
            iters.append(rep["iterations"])
            solvers.add(rep["solver"])
            segments.append(rep["segments"])
            substeps.append(rep["substeps"])
            done += 1
    except Exception as e:  # noqa: BLE001 - a failed run is a row that does not pass
        error = str(e).split(":")[0]
    tip = sim.tip_position
    return {"N": N, "dt": dt, "scheme": scheme, "gravity_number": gravity_number,
            "medium": "water" if in_water else "air", "start": start,
            "converged": done == n_steps, "steps": n_steps, "steps_done": done,
            "max_iterations": int(max(iters, default=0)),
            "mean_iterations": float(np.mean(iters)) if iters else 0.0,
            "solver": "+".join(sorted(solvers)), "max_segments": int(max(segments, default=0)),
            "max_substeps": int(max(substeps, default=0)),
            "tip_x_m": float(tip[0]), "tip_z_m": float(tip[2]),
            "tip_distance_over_L": float(np.linalg.norm(tip) / SOFT_ARM_LENGTH), "error": error}


def soft_arm_grid(Ns=(20, 60, 200), dts=(5e-4, 5e-3, 5e-2), schemes=tuple(SOFT_ARM_SCHEMES),
                  gravity_numbers=(0.1, 10.0, 1000.0), media=(False, True),
                  starts=("straight", "bent"), duration: float = 0.3, progress=None) -> list[dict]:
    """Every combination of the axes; each run lasts max(duration, 20 dt) [s]."""
    import itertools
    combos = list(itertools.product(Ns, dts, schemes, gravity_numbers, media, starts))
    out = []
    for i, (N, dt, scheme, g, water, start) in enumerate(combos):
        out.append(soft_arm_run(N, dt, scheme, g, water, start, max(duration, 20 * dt)))
        if progress:
            progress(i + 1, len(combos))
    return out


def soft_arm_grid_records(quick: bool = False) -> list[dict]:
    """validate rows of the grid: the full grid, or (quick) one N and the largest gravity number."""
    kw = {"Ns": (40,), "gravity_numbers": (1000.0,), "starts": ("straight",), "duration": 0.15} if quick else {}
    rows = []
    for r in soft_arm_grid(**kw):
        name = (f"soft_arm_N{r['N']}_dt{r['dt'] * 1e3:g}ms_{r['scheme']}_gravity{r['gravity_number']:g}"
                f"_{r['medium']}_{r['start']}")
        rec = {"case": name, "expected": float(r["steps"]), "computed": float(r["steps_done"]),
               "rel_error": 1.0 - r["steps_done"] / r["steps"], "tolerance": 0.0,
               "pass": bool(r["converged"])}
        rec.update({k: v for k, v in r.items() if k not in ("steps_done",)})
        rows.append(rec)
    return rows


def undamped_energy_drift(case: str, duration: float, progress=None,
                          solver: str = "collocation_staggered") -> dict:
    """Energy of an undamped release under the trapezoidal rule (alpha = -0.5) over `duration` s.

    case "steel": the steel cantilever (N 40, dt 2 ms) bent by a tip load P = 0.1 E I / L^2;
    "soft_arm": the soft arm (N 40, gravity number 300 but no gravity, dt 5 ms) bent into a
    quarter circle by a tip moment. The load is released by a cosine ramp (10 ms for steel,
    0.2 s for the soft arm, whose first period is 4.7 s), as in energy_history, so that the
    release does not excite the modes the grid cannot resolve; E = kinetic + elastic is then
    compared with its value at the end of the ramp. `solver`: "collocation_staggered" (what
    "auto" takes under the trapezoidal rule without node terms) or "collocation_trapezoidal"
    (the box scheme); both are collocation over all nodes, with no linear spurious modes that
    grow (docs/cosserat.md). Returns max |E(t) - E(t_ramp)| / E(t_ramp).
    """
    if solver not in ("collocation_staggered", "collocation_trapezoidal"):
        raise ValueError("solver must be 'collocation_staggered' or 'collocation_trapezoidal', "
                         f"got {solver!r}")
    from softarm import presets
    if case == "steel":
        rod, dt, ramp = presets.steel_cantilever(N=40), 2e-3, 0.01
        EI = rod.E * np.pi * 1e-12 / 4
        name, load = "tip_force", np.array([0.1 * EI / rod.length**2, 0.0, 0.0])
    elif case == "soft_arm":
        rod, dt, ramp = soft_arm(40, 300.0), 5e-3, 0.2
        EI = rod.E * np.pi * SOFT_ARM_RADIUS**4 / 4
        name, load = "tip_moment", np.array([0.0, -0.5 * np.pi * EI / SOFT_ARM_LENGTH, 0.0])
    else:
        raise ValueError(f"case must be 'steel' or 'soft_arm', got {case!r}")
    sim = Simulator(rod, dt=dt, alpha=-0.5, solver=solver)
    setattr(sim, name, load)
    sim.solve_static(4)
    n = int(round(duration / dt))
    n_ramp = int(round(ramp / dt))
    drift, iters, e_ref = 0.0, 0, None
    for i in range(n):
        lam = 0.5 * (1 + np.cos(np.pi * min((i + 1) / n_ramp, 1.0)))
        setattr(sim, name, lam * load)
        sim.step()
        iters += sim.last_report["iterations"]
        e = sim.kinetic_energy + sim.elastic_energy
        if i + 1 == n_ramp:
            e_ref = e
        elif e_ref is not None:
            drift = max(drift, abs(e - e_ref) / e_ref)
        if progress and (i + 1) % 1000 == 0:
            progress(i + 1, n)
    return {"case": case, "solver": solver, "duration_s": duration, "dt": dt, "N": rod.N,
            "energy_drift": drift, "mean_iterations": iters / max(n, 1)}


def soft_arm_energy_records(duration: float = 60.0) -> list[dict]:
    """validate rows: the 60 s undamped energy runs of issue 10 item 5 (bound: 1 %), with the
    staggered and the box scheme in arc length (the trapezoidal rule in time)."""
    rows = []
    for scheme, solver in (("staggered", "collocation_staggered"), ("box", "collocation_trapezoidal")):
        for case in ("steel", "soft_arm"):
            r = undamped_energy_drift(case, duration, solver=solver)
            rec = Row(f"soft_arm_energy_{case}_trapezoidal_{scheme}_{duration:g}s: max |dE|/E0 (bound)",
                      0.01, r["energy_drift"], 0.0, below=True).record()
            rec.update({k: v for k, v in r.items() if k != "case"})
            rows.append(rec)
    return rows
