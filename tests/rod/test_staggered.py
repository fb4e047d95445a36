"""The staggered arc-length scheme (solver="collocation_staggered"; what solver="auto" uses over
all nodes without node terms): statics against the elastica and the rod's global equilibrium,
energy, and the softest arm at small dt, where the box scheme fails."""

import numpy as np
import pytest
from softarm import validation
from softarm._native import ConvergenceError
from softarm.simulator import Simulator


def _elastica_tip(N: int) -> float:
    rod = validation.slender_rod(N)
    EI, L = validation._EI(rod), rod.length
    sim = Simulator(rod, dt=1e-3, solver="collocation_staggered")
    sim.tip_force = (EI / L**2, 0.0, 0.0)
    sim.solve_static(2)
    assert sim.last_report["arc_length_scheme"] == "staggered"
    return sim.tip_position[0] / L


def test_elastica_converges_at_second_order():
    # The elastica's tip deflection at P L^2 / E I = 1 (tabulated to 5 digits, so coarse N only).
    expected = validation.ELASTICA_DEFLECTION[1.0]
    errs = [abs(_elastica_tip(N) - expected) for N in (5, 10, 20)]
    orders = np.log2(np.asarray(errs[:-1]) / np.asarray(errs[1:]))
    assert np.all((orders > 1.8) & (orders < 2.4)), (errs, orders)
    assert errs[-1] < 5e-4 * expected


def test_hanging_rod_is_in_global_equilibrium():
    # Clamped horizontally, hanging under its weight: n(0) = int f ds and m(0) = int (p - p0) x f ds
    # ((3.1) integrated from the free end): the base carries the whole weight
    # and the weight's moment about the base, each node's cell (half cells at the ends) carrying
    # its share. The cells' balances telescope to this only if every lever and half cell is right.
    N = 40
    rod = validation.soft_arm(N, 10.0)
    sim = Simulator(rod, dt=1e-3, solver="collocation_staggered", gravity=(0.0, 0.0, -9.81))
    sim.solve_static(8)
    A = np.pi * validation.SOFT_ARM_RADIUS**2
    f = np.array([0.0, 0.0, -validation.SOFT_ARM_DENSITY * A * 9.81])  # [N/m]
    ds = validation.SOFT_ARM_LENGTH / N
    share = np.full(N + 1, ds)
    share[[0, -1]] = ds / 2
    p = np.asarray(sim.p)
    weight = share.sum() * f
    moment = np.sum(np.cross(p - p[0], share[:, None] * f[None, :]), axis=0)
    np.testing.assert_allclose(np.asarray(sim.n)[0], weight, rtol=0, atol=1e-9 * np.linalg.norm(weight))
    np.testing.assert_allclose(np.asarray(sim.m)[0], moment, rtol=0, atol=1e-9 * np.linalg.norm(moment))
    # The same hanging shape as the RK4 scheme's (fourth order) to the second-order error.
    rk4 = Simulator(rod, dt=1e-3, gravity=(0.0, 0.0, -9.81))
    rk4.solve_static(8)
    assert np.linalg.norm(sim.tip_position - rk4.tip_position) < 1e-4 * rod.length


def test_trapezoidal_rule_keeps_the_staggered_energy():
    # The released steel cantilever of `softarm validate` (auto picks the staggered scheme under
    # the trapezoidal rule in time): measured 1.2e-5; the box scheme drifted by 4.6e-4.
    _, e = validation.energy_history(-0.5, 0.0)
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-4


def _softest_bent_arm(N: int, solver: str, duration: float = 0.3) -> Simulator:
    # The grid row soft_arm_N20_dt0.5ms_trapezoidal_gravity1000_air_bent: a quarter circle
    # released under gravity, undamped (trapezoidal rule), dt = 0.5 ms.
    rod = validation.soft_arm(N, 1000.0)
    sim = Simulator(rod, dt=5e-4, alpha=-0.5, solver=solver, max_substeps=1)
    EI = rod.E * np.pi * validation.SOFT_ARM_RADIUS**4 / 4
    sim.tip_moment = (0.0, -0.5 * np.pi * EI / validation.SOFT_ARM_LENGTH, 0.0)
    sim.solve_static(4)
    sim.tip_moment = (0.0, 0.0, 0.0)
    sim.gravity = (0.0, 0.0, -9.81)
    sim.run(duration)
    return sim


def test_softest_arm_runs_where_the_box_scheme_fails():
    # The box scheme's period-2 mode grows until a step fails (at t = 0.04 s here); the
    # staggered scheme runs, and at N = 20 its tip is where the converged answer is: that of the
    # staggered scheme at N = 100 and, independently, of the box scheme at N = 150 (which
    # resolves the fall), measured 3.0 and 3.2 mm away after the 0.3 s fall (those two 0.3 mm
    # apart).
    with pytest.raises(ConvergenceError):
        _softest_bent_arm(20, "collocation_trapezoidal")
    coarse = _softest_bent_arm(20, "auto")
    assert coarse.last_report["arc_length_scheme"] == "staggered"
    fine = _softest_bent_arm(100, "collocation_staggered")
    box = _softest_bent_arm(150, "collocation_trapezoidal")
    L = validation.SOFT_ARM_LENGTH
    assert np.linalg.norm(fine.tip_position - box.tip_position) < 5e-3 * L
    assert np.linalg.norm(coarse.tip_position - fine.tip_position) < 0.03 * L
