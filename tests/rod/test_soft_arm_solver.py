"""Soft arms at control-rate steps (issue 10 items 1, 5, 7): solver="auto", its report,
substepping, and the energy of the box scheme. The full grid runs in `softarm validate`."""

import numpy as np
import pytest
from softarm import presets, validation
from softarm._native import ConvergenceError
from softarm.simulator import Simulator

# A coarse corner of the validate grid: the softest arm (gravity number 1000, E 3.4 kPa) at the
# extremes of dt, with the smallest and a larger N, in air and water, each scheme.
COARSE = [(20, 5e-4, "trapezoidal", False), (20, 5e-3, "bdf2", True), (20, 5e-2, "damped", False),
          (100, 5e-3, "trapezoidal", False), (100, 5e-3, "damped", True), (100, 5e-2, "bdf2", False)]


@pytest.mark.parametrize("N, dt, scheme, water", COARSE)
def test_softest_arm_converges_at_every_step(N, dt, scheme, water):
    r = validation.soft_arm_run(N, dt, scheme, 1000.0, water, "straight", max(0.1, 6 * dt))
    assert r["converged"], r
    assert r["solver"] and r["max_segments"] >= 1
    # It hangs and swings below the base, stretched by its weight but not torn apart.
    assert r["tip_z_m"] < 0.0 and r["tip_distance_over_L"] < 2.5


def test_bent_start_converges():
    r = validation.soft_arm_run(40, 5e-3, "bdf2", 10.0, False, "bent", 0.1)
    assert r["converged"], r


def test_report_says_what_auto_picked():
    steel = Simulator(presets.steel_cantilever(N=40), dt=2e-3, gravity=(-9.81, 0, 0))
    steel.step()  # the first step after rest is implicit Euler (c0 = 1/dt): exponent 7.07
    steel.step()
    rep = steel.last_report
    assert rep["solver"] == "shooting" and rep["segments"] == 1
    assert rep["sensitivity_exponent"] == pytest.approx(8.66, abs=0.01)  # sqrt(1.5/dt) (rho A/EI)^(1/4) L
    assert rep["substeps"] == 1
    arm = Simulator(validation.soft_arm(100, 1000.0), dt=5e-3, gravity=(0, 0, -9.81))
    for _ in range(3):
        arm.step()
    rep = arm.last_report
    assert rep["solver"] == "collocation" and rep["arc_length_scheme"] == "rk4"
    # ceil(exponent / kSegmentExponent), kSegmentExponent = 3, rounded up to whole groups of 4 SIMD
    # lanes (cpp/include/softarm/solver_choice.hpp)
    assert rep["segments"] == 4 * int(np.ceil(np.ceil(rep["sensitivity_exponent"] / 3.0) / 4))
    coarse = Simulator(validation.soft_arm(20, 1000.0), dt=5e-4, gravity=(0, 0, -9.81))
    coarse.step()
    # lambda ds beyond RK4's reach: every node's unknowns, by the staggered scheme
    assert coarse.last_report["arc_length_scheme"] == "staggered"
    assert coarse.last_report["segments"] == 20


def test_single_shooting_alone_fails_on_the_soft_arm():
    # What issue 10 reported (residual 1e30 at the first steps), and what auto avoids.
    sim = Simulator(validation.soft_arm(100, 300.0), dt=1e-3, solver="shooting", max_substeps=1,
                    gravity=(0, 0, -9.81))
    with pytest.raises(ConvergenceError):
        for _ in range(20):
            sim.step()


def _hard_step_run(max_substeps):
    # A 50 ms step of the softest arm needs about 25 Newton iterations; with at most 4 the
    # full steps fail, while halves to eighths converge (measured: 2, 2, 4, 4 substeps).
    sim = Simulator(validation.soft_arm(20, 1000.0), dt=5e-2, max_iterations=4,
                    max_substeps=max_substeps, gravity=(0, 0, -9.81))
    subs = []
    for _ in range(4):
        sim.step()
        subs.append(sim.last_report["substeps"])
    return sim, subs


def test_failed_step_is_retried_in_substeps():
    with pytest.raises(ConvergenceError):
        _hard_step_run(1)
    sim, subs = _hard_step_run(8)
    assert max(subs) > 1
    assert sim.time == pytest.approx(0.2, abs=1e-12)
    # Against the same arm stepped at dt / 8 throughout: measured 3.0 cm apart after the 0.2 s
    # fall (full 50 ms steps with enough iterations: 1.7 cm); each retry starts with an
    # implicit Euler substep, which damps more than BDF2.
    ref = Simulator(validation.soft_arm(20, 1000.0), dt=5e-2 / 8, gravity=(0, 0, -9.81))
    for _ in range(32):
        ref.step()
    assert np.linalg.norm(sim.tip_position - ref.tip_position) < 0.25 * 0.2


def test_max_substeps_is_validated():
    with pytest.raises(ValueError, match="max_substeps"):
        Simulator(presets.steel_cantilever(N=10), dt=1e-3, max_substeps=0)


@pytest.mark.parametrize("solver", ["collocation_staggered", "collocation_trapezoidal"])
def test_collocation_schemes_keep_the_energy_of_the_soft_arm(solver):
    # Short version of the 60 s validate rows (trapezoidal rule in time).
    r = validation.undamped_energy_drift("soft_arm", 3.0, solver=solver)
    assert r["solver"] == solver
    assert r["energy_drift"] < 0.01


def test_energy_drift_names_the_solvers_it_takes():
    with pytest.raises(ValueError, match="collocation_staggered"):
        validation.undamped_energy_drift("soft_arm", 1.0, solver="shooting")
