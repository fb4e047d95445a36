"""Beam model (2.3)-(2.7): printed matrix, exact modal frequencies (Errata E1), (2.14)/(2.15)."""

import numpy as np
import pytest
from softarm.beam import (
    BeamParams,
    exact_counterpart,
    exact_free_vibration,
    exact_frequencies,
    initial_condition_2_14,
    model_frequencies,
    state_space,
    stiffness_stencil,
)
from softarm.beam.model import _cantilever_beta_L
from softarm.beam.regulator import beam_plant, settling_time, simulate_closed_loop
from softarm.published import section

P = BeamParams.table_2_1()

pytestmark = pytest.mark.usefixtures("single_thread_blas")



def test_printed_matrix_entries_match_the_dissertation():
    Ah = stiffness_stencil(8, "printed")
    # rows as printed after (2.5)
    assert list(Ah[0, :3]) == [5, -4, 1]
    assert list(Ah[1, :4]) == [-4, 6, -4, 1]
    assert list(Ah[3, 1:6]) == [1, -4, 6, -4, 1]
    assert list(Ah[-2, -4:]) == [1, -4, 6, -3]
    assert list(Ah[-1, -3:]) == [1, -3, 2]
    assert np.count_nonzero(Ah[0]) == 3 and np.count_nonzero(Ah[-1]) == 3
    np.testing.assert_array_equal(Ah, Ah.T)


def test_cantilever_roots_match_textbook_values():
    # beta_n L for a clamped-free beam (DESIGN.md section 7, standard tables)
    np.testing.assert_allclose(_cantilever_beta_L(4), [1.8751, 4.6941, 7.8548, 10.9955],
                               atol=1e-4)


@pytest.mark.parametrize("bc", ["clamped_free", "pinned_guided", "printed"])
def test_first_three_frequencies_within_2_percent_at_N40(bc):
    kind, length = exact_counterpart(P, 40, bc)
    exact = exact_frequencies(P, kind, 3, length)
    model = model_frequencies(P, 40, bc)[:3]
    assert np.all(np.abs(model / exact - 1) < 0.02), (model, exact)


def test_errata_E1_values():
    # DESIGN.md E1: printed A_h gives 0.0642 rad/s; pinned-guided exact 0.0658; clamped-free
    # exact 0.0938 for Table 2.1.
    assert round(model_frequencies(P, 40, "printed")[0], 4) == 0.0642
    assert round(exact_frequencies(P, "pinned_guided", 1)[0], 4) == 0.0658
    assert round(exact_frequencies(P, "clamped_free", 1)[0], 4) == 0.0938
    # the printed tip conditions are a guided end at L + h/2: the model is then exact up to the
    # known central-difference dispersion omega = b (2 sin(k h / 2) / h)^2
    h = P.L_m / 40
    k = (2 * np.arange(1, 4) - 1) * np.pi / (2 * (P.L_m + h / 2))
    disc = P.b * (2 * np.sin(k * h / 2) / h) ** 2
    # eigenvalue round-off: eps * ||A_h|| / lambda_1 ~ 1e-9 relative
    np.testing.assert_allclose(model_frequencies(P, 40, "printed")[:3], disc, rtol=1e-8)


def test_clamped_free_is_a_cantilever_stencil():
    Ah = stiffness_stencil(8, "clamped_free")
    assert list(Ah[0, :3]) == [7, -4, 1]
    assert list(Ah[-1, -3:]) == [2, -4, 2]
    # symmetric after halving the tip row (half mass at the free end)
    W = np.diag([1.0] * 7 + [0.5])
    np.testing.assert_allclose(W @ Ah, (W @ Ah).T)


def test_state_space_shapes_and_blocks():
    A, B, C, D = state_space(P, 5)
    assert A.shape == (10, 10) and B.shape == (10, 5) and C.shape == (10, 10) and D.shape == (10, 5)
    np.testing.assert_array_equal(A[:5, 5:], np.eye(5))
    np.testing.assert_array_equal(B[5:], np.eye(5))
    np.testing.assert_allclose(A[5:, :5], -P.b2 / (P.L_m / 5) ** 4 * stiffness_stencil(5))


def test_numerical_free_vibration_error_within_published_bound():
    # Fig. 2.2: "the magnitude does not exceed 0.08 m within the first 5 s" (read off a figure;
    # our model gives 0.082 m: the printed guided end sits at L + h/2, so the mode of (2.15)
    # runs 2.4% fast against the model). Agreement to figure-reading precision (10%).
    bound = section("beam_hinf_ch2_1")["reported_numerical_error_m"]["max_abs_error_first_5s_vs_eq_2_15"]
    A, *_ = state_space(P, 40, "printed")
    t, X = simulate_closed_loop(A, initial_condition_2_14(P, 40), T_s=5.0, dt_s=0.01)
    x = P.L_m * np.arange(1, 41) / 40
    err = np.max(np.abs(X[:, :40] - exact_free_vibration(P, "pinned_guided", x, t)))
    assert abs(err / bound - 1) < 0.1, err


def test_cantilever_modal_series_reproduces_initial_shape():
    x = np.linspace(0.05, 0.95, 10)
    w0 = exact_free_vibration(P, "clamped_free", x, np.array([0.0]), n_modes=40)[0]
    np.testing.assert_allclose(w0, np.sin(1.5 * np.pi * x / P.L_m), atol=5e-3)


def test_clamped_free_model_follows_exact_first_mode():
    # started in the exact first cantilever mode, the exact solution is phi_1(x) cos(omega_1 t)
    from softarm.beam.model import cantilever_mode_shape

    N = 40
    A, *_ = state_space(P, N, "clamped_free")
    x = P.L_m * np.arange(1, N + 1) / N
    phi = cantilever_mode_shape(_cantilever_beta_L(1)[0], x / P.L_m)
    phi /= np.max(np.abs(phi))
    t, X = simulate_closed_loop(A, np.concatenate([phi, np.zeros(N)]), T_s=20.0, dt_s=0.1)
    w1 = exact_frequencies(P, "clamped_free", 1)[0]
    exact = np.outer(np.cos(w1 * t), phi)
    assert np.max(np.abs(X[:, :N] - exact)) < 0.02


def test_bad_inputs_raise_named_errors():
    with pytest.raises(ValueError, match="E_Pa"):
        BeamParams(-1.0, 1100.0, 1.0, 1e-3, 1e-7)
    with pytest.raises(ValueError, match="bc must be"):
        stiffness_stencil(10, "clamped")
    with pytest.raises(ValueError, match="N"):
        state_space(P, 2)


def test_regulator_plant_shapes_2_8():
    N = 4
    full = beam_plant(P, N, reduced=False)
    assert full.B1.shape == (2 * N, 4 * N) and full.C1.shape == (3 * N, 2 * N)
    assert full.D11.shape == (3 * N, 4 * N) and full.D12.shape == (3 * N, N)
    assert np.linalg.norm(full.D11, 2) == pytest.approx(1.0)
    red = beam_plant(P, N)
    assert red.B1.shape == (2 * N, N)


def test_settling_time():
    t = np.linspace(0, 10, 1001)
    w = np.exp(-t)[:, None] * np.ones((1, 3))
    assert settling_time(t, w, 0.02) == pytest.approx(-np.log(0.02), abs=0.011)
    assert settling_time(t, np.ones((1001, 2)), 0.02) == np.inf
