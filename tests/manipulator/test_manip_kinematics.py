"""Kinematics (2.16)-(2.18), the model preset's coordinate convention (E10) and signals (2.27)-(2.29).

Answers: closed-form geometry, the dissertation's printed numbers (Section 2.2.4-2.2.10).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from softarm.manipulator import kinematics as K
from softarm.manipulator import signals
from softarm.manipulator.model import model_9mm_borrowed, printed_model_25mm
from softarm.published import section

REF = section("manipulator_2dof_ch2_2")


@pytest.mark.parametrize("d", K.EXTENSIONS_M)
def test_equal_heights_put_tip_on_axis(d):
    x, y = K.forward_kinematics(2.5e-3, 2.5e-3, d)
    assert x == pytest.approx(0.0, abs=1e-15)
    assert y == pytest.approx(d + 2.5e-3, rel=1e-12)


def test_extreme_tilt_matches_closed_form():
    d = 25e-3
    # p1 - p2 = 1 mm over l = 6.5 mm: phi = atan(1/6.5); tip at d sin(phi), d cos(phi) + 2.5 mm
    x, y = K.forward_kinematics(3e-3, 2e-3, d)
    phi = np.arctan(1 / 6.5)
    assert x == pytest.approx(d * np.sin(phi), rel=1e-12)
    assert y == pytest.approx(d * np.cos(phi) + 2.5e-3, rel=1e-12)
    wx, _ = K.workspace(d, n=11)
    assert np.max(np.abs(wx)) == pytest.approx(d * np.sin(phi), rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(2e-3, 3e-3), st.floats(2e-3, 3e-3), st.sampled_from(K.EXTENSIONS_M))
def test_inverse_kinematics_round_trip(p1, p2, d):
    x, y = K.forward_kinematics(p1, p2, d)
    q1, q2 = K.inverse_kinematics(x, y, d)
    assert q1 == pytest.approx(p1, abs=1e-12)
    assert q2 == pytest.approx(p2, abs=1e-12)
    theta, rho = K.polar(x, y)
    xb, yb = K.cartesian(theta, rho)
    assert xb == pytest.approx(x, abs=1e-15) and yb == pytest.approx(y, abs=1e-15)


@pytest.mark.parametrize("d_mm", [25, 9])
@pytest.mark.parametrize("shape", signals.SHAPES)
def test_reference_paths_lie_in_workspace(d_mm, shape):
    t = np.linspace(0, 60, 601)
    r = signals.reference_path(shape, t, d_mm=d_mm) * 1e-3
    assert np.all(K.in_workspace(r[:, 0], r[:, 1], d_mm * 1e-3))


def test_ellipse_is_eq_2_27():
    a, b, g = (REF["reference_trajectory_eq_2_27"]["d25mm"][k] for k in ("alpha", "beta", "gamma"))
    r = signals.ellipse(np.array([0.0, 15.0, 30.0, 45.0, 60.0]))
    np.testing.assert_allclose(r, [[0, b + g], [a, b], [0, b - g], [-a, b], [0, b + g]],
                               atol=1e-12)


@pytest.mark.parametrize("shape", ["half_ellipse", "quarter_ellipse"])
def test_half_and_quarter_paths_are_closed_and_on_the_ellipse(shape):
    a, b, g = signals.ellipse_parameters(25)
    t = np.linspace(0, 60, 2001)
    r = signals.reference_path(shape, t)
    np.testing.assert_allclose(r[0], r[-1], atol=1e-9)
    assert r[:, 1].min() == pytest.approx(b, abs=1e-9)       # flat side on y = beta
    on_ellipse = (r[:, 0] / a) ** 2 + ((r[:, 1] - b) / g) ** 2
    assert np.all(on_ellipse <= 1 + 1e-6)


def test_disturbance_and_noise_amplitudes_and_frequencies():
    t = np.linspace(0, 2400, 240001)
    d = signals.disturbance(t)
    n = signals.noise(t)
    np.testing.assert_allclose(np.abs(d).max(axis=0), [0.00015, 0.00045], rtol=1e-4)
    np.testing.assert_allclose(np.abs(n).max(axis=0), [0.3, 0.3], rtol=1e-4)
    np.testing.assert_allclose(signals.NOISE_FREQS_RAD_S, [np.pi / 60, 0.5 * np.pi / 60])
    np.testing.assert_allclose(signals.DISTURBANCE_FREQS_RAD_S, [3 * np.pi / 60, 2 * np.pi / 60])


def test_model_deviation_convention():
    m = printed_model_25mm()
    np.testing.assert_array_equal(m.A, np.array(REF["identified_model_d25mm"]["A"]))
    assert m.rho0_mm == pytest.approx(27.5, abs=1e-9)    # "rho is about 27.5 mm at rest" (E10)
    assert model_9mm_borrowed().rho0_mm == pytest.approx(11.5, abs=1e-9)  # beta of (2.27), 9 mm
    # zero input -> zero output: the state-space model has no offset
    G0 = -m.C @ np.linalg.solve(m.A, m.B) + m.D
    assert np.all(np.isfinite(G0))
    # operating point maps to zero deviation and back
    y = m.tip_to_output(np.array([0.0]), np.array([27.5]))
    np.testing.assert_allclose(y, [[0.0, 0.0]], atol=1e-12)
    r = signals.ellipse(np.linspace(0, 60, 50))
    back = m.output_to_tip(m.tip_to_output(r[:, 0], r[:, 1]))
    np.testing.assert_allclose(back, r, atol=1e-12)


def test_open_loop_time_constants_are_slow():
    # Errata E10: time constants about 15 s and 200 s
    ev = np.linalg.eigvals(printed_model_25mm().A)
    slow = sorted(-1 / ev.real)[-2:]
    assert 13 < slow[0] < 17 and 180 < slow[1] < 210


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="extension length"):
        K.forward_kinematics(2e-3, 2e-3, -1.0)
    with pytest.raises(ValueError, match="d_mm"):
        signals.ellipse_parameters(12)
    with pytest.raises(ValueError, match="shape"):
        signals.reference_path("circle", np.zeros(3))
