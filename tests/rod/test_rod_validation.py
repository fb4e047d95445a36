"""The solver against answers we did not compute (shared/DESIGN.md section 7), at N = 40."""

import itertools

import numpy as np
import pytest
from softarm import validation as v


def _check(rows):
    for row in rows:
        rec = row.record()
        assert rec["pass"], rec


@pytest.mark.parametrize("alpha", sorted(v.ELASTICA_DEFLECTION))
def test_elastica_tip_load_within_half_percent(alpha):
    rod = v.slender_rod(40)
    EI, L = v._EI(rod), rod.length
    sim = v._static(rod, steps=max(2, int(2 * alpha)), tip_force=(alpha * EI / L**2, 0.0, 0.0))
    assert sim.tip_position[0] / L == pytest.approx(v.ELASTICA_DEFLECTION[alpha], rel=5e-3)


def test_elastica_shortening_and_tip_angle():
    _check(v.elastica_cases())


def test_tip_moment_is_a_circular_arc():
    _check(v.tip_moment_case(turns=0.25))
    _check(v.tip_moment_case(turns=0.4))


def test_torsion_and_tension():
    _check(v.torsion_tension_cases())


def test_shear_deflection_of_a_stubby_rod():
    _check(v.shear_deflection_case())


def test_rk4_static_error_is_fourth_order_in_N():
    order, errs = v.convergence_order()
    assert all(b < a for a, b in itertools.pairwise(errs))
    assert 3.8 < order < 4.2


def test_cantilever_frequencies_match_euler_bernoulli():
    _check(v.cantilever_frequency_cases())


def test_trapezoidal_conserves_energy():
    _, e = v.energy_history(-0.5, 0.0)
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-3


def test_bdf2_with_damping_decays_monotonically():
    _, e = v.energy_history(0.0, 2e-3)
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 0.5 * e[0]


def test_trapezoidal_frequency_map_is_the_identity_for_small_dt():
    assert v.trapezoidal_frequency(10.0, 1e-7) == pytest.approx(10.0, rel=1e-9)
