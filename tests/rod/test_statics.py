"""Statics (issue 10, item 3), the shear coefficient (item 4) and errors that help (item 6)."""

import warnings

import numpy as np
import pytest
from softarm import presets, validation
from softarm.energy_descent import minimize_energy
from softarm.rod import Rod
from softarm.simulator import ConvergenceError, Simulator
from softarm.statics import SelfIntersectionWarning


def test_euler_buckling_load_from_the_stability_check():
    rod, _, pcr = validation.column(20)
    sim = Simulator(rod, dt=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim.tip_force = (0.0, 0.0, -0.98 * pcr)
        below = sim.solve_static(follow_unstable=False)
        sim.tip_force = (0.0, 0.0, -1.02 * pcr)
        above = sim.solve_static(follow_unstable=False)
    assert below.stable and below.eigenvalue > 0
    assert not above.stable and above.eigenvalue < 0
    assert abs(sim.tip_position[0]) < 1e-9  # the straight column, as asked


@pytest.mark.parametrize("factor", [1.5, 3.0])
def test_post_buckled_column_is_the_stable_elastica(factor):
    rod, EI, pcr = validation.column(20)
    sim = Simulator(rod, dt=1e-3)
    sim.tip_force = (0.0, 0.0, -factor * pcr)
    res = sim.solve_static()
    lateral, axial = validation.elastica_column_tip(factor * pcr, EI, rod.length)
    tip = sim.tip_position
    assert res.stable and res.followed_unstable_mode >= 1
    assert np.hypot(tip[0], tip[1]) == pytest.approx(lateral, rel=5e-3)
    assert tip[2] == pytest.approx(axial, rel=5e-3)


def test_hanging_soft_arm_default_call_is_physical_and_stable():
    sim = Simulator(validation.hanging_soft_arm(30), dt=1e-3, gravity=(0, 0, -9.81))
    res = sim.solve_static()
    assert res.stable and res.eigenvalue > 0
    assert not res.self_intersecting
    tip = sim.tip_position
    # It hangs: below the clamp by more than the rod's length (it stretches), slightly forward.
    assert tip[2] < -sim.rod.length and 0 < tip[0] < 0.2 * sim.rod.length


def test_hanging_soft_arm_matches_energy_descent():
    # A different discretization and solver: descent on the discrete energy from the straight rod.
    sim = Simulator(validation.hanging_soft_arm(24), dt=1e-3, gravity=(0, 0, -9.81))
    sim.solve_static()
    p, _, _ = minimize_energy(sim)
    # 2.1e-3 L apart at N = 24 (RK4 is 2.3e-3 L off its N = 160 value here); a loop is ~0.7 L away.
    assert np.linalg.norm(p[-1] - sim.tip_position) < 5e-3 * sim.rod.length


def test_single_full_step_loop_is_flagged():
    # One full-load Newton solve from the straight rod finds a loop through itself here.
    sim = Simulator(validation.hanging_soft_arm(40, E=4e4), dt=1e-3, gravity=(0, 0, -9.81))
    with pytest.warns(SelfIntersectionWarning):
        res = sim.solve_static(1, follow_unstable=False)
    assert res.self_intersecting and not res.stable
    default = sim.solve_static()
    assert default.stable and not default.self_intersecting


def test_shear_coefficient_default_and_override():
    rod = Rod(length=1.0, N=10, radius=0.01, E=1e6, density=1000, poisson=0.3)
    nu = 0.3
    assert rod.model().shear_coefficient == pytest.approx(6 * (1 + nu) ** 2 / (7 + 12 * nu + 4 * nu**2))
    assert rod.with_(shear_coefficient=4 / 3).model().shear_coefficient == pytest.approx(4 / 3)
    with pytest.raises(ValueError, match="shear_coefficient"):
        rod.with_(shear_coefficient=-1.0).model()


def test_timoshenko_cantilever_matches_theory_and_pyelastica():
    for row in validation.timoshenko_cantilever_cases(N=40):
        assert row.record()["pass"], row.record()


def test_convergence_error_carries_its_numbers():
    rod = validation.hanging_soft_arm(40, E=5e3)
    sim = Simulator(rod, dt=1e-3, gravity=(0, 0, -9.81), solver="shooting")
    with pytest.raises(ConvergenceError) as info:
        sim.solve_static(1)
    e = info.value
    assert e.residual > 1e-7 and e.iterations > 0 and e.solver == "shooting" and e.t == 0.0
    assert "solver='auto'" in e.advice and e.advice in str(e)


def test_dynamic_convergence_error_advice_names_the_amplification():
    # The soft arm's first undamped step at dt = 1 ms: single shooting's k L is about 50.
    sim = Simulator(validation.hanging_soft_arm(20), dt=1e-3, gravity=(0, 0, -9.81), solver="shooting")
    with pytest.raises(ConvergenceError) as info:
        sim.step()
    e = info.value
    assert e.t == 0.0 and e.solver == "shooting" and e.iterations >= 0 and e.residual >= 1e29
    assert "overflowed" in e.advice and "k L is about" in e.advice and "solver='auto'" in e.advice
    assert sim.time == 0.0  # the state is unchanged


@pytest.mark.parametrize("N", [0, 1, 3, 2.5, True])
def test_too_few_intervals_are_rejected(N):
    with pytest.raises(ValueError, match="N .*>= 4"):
        Rod(length=1.0, N=N, radius=0.01, E=1e6, density=1000).model()


@pytest.mark.parametrize("make", [presets.hydrogel_arm, presets.silicone_table_3_1_literal,
                                  presets.steel_cantilever])
def test_presets_reject_N_zero(make):
    with pytest.raises(ValueError, match="N .*>= 4"):
        make(N=0)


def test_rod_rejects_N_zero_at_construction():
    with pytest.raises(ValueError, match="N .*>= 4, got 0"):
        Rod(length=1.0, N=0, radius=0.01, E=1e6, density=1000)


def test_coarse_rod_for_its_load_is_an_error_naming_N():
    sim = Simulator(validation.hanging_soft_arm(8), dt=1e-3, gravity=(0, 0, -9.81))
    with pytest.raises(ValueError, match=r"N must be >= \d+"):
        sim.solve_static()


def test_negative_drag_is_rejected():
    sim = Simulator(presets.steel_cantilever(N=10), dt=1e-3)
    for C in (-1.0, (1.0, -0.1, 1.0)):
        with pytest.raises(ValueError, match="drag"):
            sim.drag = C
    with pytest.raises(ValueError, match="drag"):
        sim.native.drag = -np.eye(3)


def test_duration_must_be_a_multiple_of_dt():
    sim = Simulator(presets.steel_cantilever(N=10), dt=2e-3)
    with pytest.raises(ValueError, match="multiple of dt"):
        sim.run(duration=3e-3)
    with pytest.raises(ValueError, match="multiple of dt"):
        sim.run(duration=1e-4)
    traj = sim.run(duration=4e-3, record=())
    assert traj.t[-1] == pytest.approx(4e-3)


def test_static_solve_beyond_the_turn_bound_is_not_committed():
    sim = Simulator(validation.hanging_soft_arm(20, E=2e4), dt=1e-3, gravity=(0, 0, -9.81))
    p0 = sim.p.copy()
    rep, _ = sim.native.solve_static_at(1.0, np.zeros(6), 0.05)
    assert rep["turn"] > 0.05  # the full load bends it by far more (or does not converge)
    np.testing.assert_array_equal(sim.p, p0)  # the straight rod is still the state
    rep, _ = sim.native.solve_static_at(1e-4, np.zeros(6), 0.05)
    assert rep["converged"] and rep["turn"] < 0.05
    assert not np.array_equal(sim.p, p0)  # a small step within the bound is committed


def test_stalled_continuation_error_carries_its_numbers():
    from softarm.statics import solve_static

    sim = Simulator(validation.hanging_soft_arm(20), dt=1e-3, gravity=(0, 0, -9.81))
    with pytest.raises(ConvergenceError) as info:
        solve_static(sim, min_step=0.4)  # the full and the half load both turn it too far
    e = info.value
    assert e.iterations > 0 and e.solver == "auto" and e.t == 0.0 and e.residual >= 0
    assert "load fraction" in str(e) and "limit point" in e.advice
    assert np.allclose(sim.p[:, 0], sim.rod.s)  # left at the last accepted (unloaded) shape


def test_lateral_torsional_buckling_of_a_strip_under_its_weight():
    # Bending-torsion coupling of the second variation against the classical 12.85 sqrt(EI GJ).
    (row,) = validation.lateral_torsional_buckling_case(N=20)
    assert row.record()["pass"], row.record()


def test_advice_names_the_segments_that_condition_the_step():
    # max_substeps=1: the advice about this step, not about its last substep at dt / 8
    sim = Simulator(validation.hanging_soft_arm(40), dt=1e-3, gravity=(0, 0, -9.81),
                    solver="multiple_shooting", segments=8, max_substeps=1)
    with pytest.raises(ConvergenceError) as info:
        sim.step()
    e = info.value
    # k L about 112 for shear at c0 = 1/dt: 8 segments see exp(14) each; 38 would see exp(3).
    assert e.solver == "multiple_shooting" and "had 8 segments" in e.advice
    assert "segments=38" in e.advice


def test_advice_of_a_failed_box_scheme_step_names_the_scheme_and_the_unresolved_bend():
    # The box scheme at N = 20 on the softest arm at dt = 0.5 ms (the grid row that failed before
    # "auto" took the staggered scheme): its period-2 mode grows until a step fails. The advice
    # must not offer more segments (the box scheme already has one per interval) and must name
    # the unresolved bend.
    rod = validation.soft_arm(20, 1000.0)
    sim = Simulator(rod, dt=5e-4, alpha=-0.5, solver="collocation_trapezoidal",
                    gravity=(0.0, 0.0, -9.81))
    with pytest.raises(ConvergenceError) as info:
        sim.run(0.3)
    e = info.value
    assert sim.last_report["arc_length_scheme"] == "trapezoidal"
    assert "trapezoidal rule in arc length over all 20 intervals" in e.advice
    assert "segments=" not in e.advice and "more nodes (N)" in e.advice
