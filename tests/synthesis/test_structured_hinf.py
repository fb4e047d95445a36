"""Structured H-inf synthesis: half-steps against direct SDPs, Algorithms 1-3, errors."""

import numpy as np
import pytest
from softarm.beam.regulator import beam_plant
from softarm.synthesis.bmi import algorithm1, algorithm2, initialize
from softarm.synthesis.lmi import (
    k_step,
    k_step_cvxpy,
    k_step_unstructured,
    lmi_gamma,
    lmi_max_eig,
    p_step,
    p_step_sdp,
    stabilizability_P0,
    unstructured_optimum_sdp,
)
from softarm.synthesis.plant import (
    RegulatorPlant,
    banded_mask,
    closed_loop_norm,
    diagonal_mask,
    full_mask,
    tridiagonal_mask,
)

pytestmark = pytest.mark.usefixtures("single_thread_blas")



@pytest.fixture(scope="module")
def beam5():
    return beam_plant(N=5)


@pytest.fixture(scope="module")
def init5(beam5):
    return initialize(beam5, tridiagonal_mask(5), rows_per_round=1)


def test_masks():
    m = tridiagonal_mask(4)
    assert m.shape == (4, 8) and m.sum() == 2 * (3 * 4 - 2)
    assert not m[0, 2] and m[0, 1] and m[3, 7] and not m[3, 4]
    assert diagonal_mask(3).sum() == 6
    assert banded_mask(5, 2, blocks=1).sum() == 5 + 2 * 4 + 2 * 3
    assert full_mask(2, 3).all()


@pytest.mark.parametrize("N", [4, 6])
def test_k_step_matches_direct_sdp(N):
    plant = beam_plant(N=N)
    P0 = stabilizability_P0(plant)
    K0 = -plant.B2.T @ P0
    for mask in (tridiagonal_mask(N), full_mask(plant.nu, plant.n)):
        ours = k_step(plant, P0, mask, K0)
        _, g_sdp = k_step_cvxpy(plant, P0, mask)
        assert ours.gamma_lmi == pytest.approx(g_sdp, rel=1e-5)
        assert lmi_max_eig(plant, P0, ours.K, ours.gamma_lmi) < 0
        assert np.all(ours.K[~mask] == 0)
    closed = k_step_unstructured(plant, P0)
    assert closed.gamma_lmi == pytest.approx(g_sdp, rel=1e-5)


def test_p_step_matches_direct_sdp_and_certified_norm(beam5, init5):
    K = init5.K
    ps = p_step(beam5, K)
    _, g_sdp = p_step_sdp(beam5, K)
    norm = closed_loop_norm(beam5, K).gamma
    # for fixed K the optimal gamma of (2.10) is the closed-loop norm
    assert g_sdp == pytest.approx(norm, rel=1e-4)
    assert ps.norm.gamma == pytest.approx(norm, rel=1e-6)
    # the returned P certifies (2.10) at gamma_lmi; its tightest level lies in [norm, gamma_lmi]
    assert ps.lmi_max_eig < 0
    g_P = lmi_gamma(beam5, ps.P, K)
    assert norm * (1 - 1e-6) <= g_P <= ps.gamma_lmi * (1 + 1e-9)


def test_controllability_lmi_2_11_both_methods(beam5):
    for method in ("riccati", "sdp"):
        P0 = stabilizability_P0(beam5, method=method)
        A, B = beam5.A, beam5.B2
        assert np.max(np.linalg.eigvalsh(A.T @ P0 + P0 @ A - P0 @ B @ B.T @ P0)) < 0
        assert np.min(np.linalg.eigvalsh(P0)) > 0


# Algorithms 1-3 (descent, certificate, structure, step rules): test_algorithms_progress.py


def test_unstructured_optimum_is_a_lower_bound(beam5, init5):
    _, g_u = unstructured_optimum_sdp(beam5)
    # Errata E4: the unstructured optimum of the printed problem is the feedthrough floor 1
    assert 1.0 - 1e-4 <= g_u <= 1.0 + 1e-3
    res = algorithm2(beam5, tridiagonal_mask(5), init=init5, max_iter=5)
    assert res.gamma_certified >= g_u - 1e-4


def _decoupled_plant():
    """Two independent single-input plants: the block-diagonal mask loses nothing, so the
    structured optimum equals the unstructured one, max of the two sub-optima."""
    from scipy.linalg import block_diag

    rng = np.random.default_rng(7)
    subs = []
    for _ in range(2):
        A = rng.standard_normal((2, 2)) + 0.3 * np.eye(2)
        subs.append(RegulatorPlant(A, rng.standard_normal((2, 1)), rng.standard_normal((2, 1)),
                                   np.vstack([rng.standard_normal((1, 2)), np.zeros((1, 2))]),
                                   np.array([[0.2], [0.0]]), np.array([[0.0], [1.0]])))
    big = RegulatorPlant(*[block_diag(getattr(subs[0], a), getattr(subs[1], a))
                           for a in ("A", "B1", "B2", "C1", "D11", "D12")])
    return big, subs


def test_structured_optimum_cross_checked_with_direct_sdp():
    from softarm.synthesis.quasi_newton import quasi_newton

    big, subs = _decoupled_plant()
    _, g_big = unstructured_optimum_sdp(big)
    g_subs = [unstructured_optimum_sdp(s)[1] for s in subs]
    assert g_big == pytest.approx(max(g_subs), rel=1e-4)
    mask = np.array([[1, 1, 0, 0], [0, 0, 1, 1]], dtype=bool)
    K0 = -big.B2.T @ stabilizability_P0(big)  # block diagonal: the (2.11) Riccati decouples
    assert np.all(np.abs(K0[~mask]) < 1e-9)
    res = quasi_newton(big, mask, np.where(mask, K0, 0.0), restarts=2, time_limit_s=30)
    assert np.all(res.K[~mask] == 0)
    assert res.gamma_certified >= g_big * (1 - 1e-4)
    # the optimum is an infimum approached as the gains grow without bound (the SDP's K has
    # entries ~1e5), so a finite-gain descent method gets within 1 %, not to the digit
    assert res.gamma_certified <= g_big * 1.01


def test_decay_rate_and_gain_bound(beam5):
    mask = tridiagonal_mask(5)
    res = algorithm1(beam5, mask, decay_rate=0.5, gain_bound=20.0, max_iter=5,
                     rows_per_round=5)
    Acl = beam5.A + beam5.B2 @ res.K
    assert np.max(np.linalg.eigvals(Acl).real) < -0.5
    assert np.max(np.abs(res.K)) <= 20.0
    assert np.all(res.K[~mask] == 0)


def test_non_stabilizable_plant_raises():
    A = np.diag([1.0, -1.0])
    plant = RegulatorPlant(A, np.eye(2), np.array([[0.0], [1.0]]), np.eye(2),
                           np.zeros((2, 2)), np.array([[0.0], [1.0]]), name="toy")
    with pytest.raises(ValueError, match="not stabilizable"):
        algorithm1(plant, full_mask(1, 2))


def test_mask_that_cannot_stabilize_raises():
    A = np.diag([1.0, 2.0])
    plant = RegulatorPlant(A, np.eye(2), np.eye(2), np.vstack([np.eye(2), np.zeros((2, 2))]),
                           np.zeros((4, 2)), np.vstack([np.zeros((2, 2)), np.eye(2)]), "toy2")
    mask = np.array([[False, False], [False, True]])
    with pytest.raises(ValueError, match="mask cannot stabilize"):
        algorithm2(plant, mask)
    with pytest.raises(ValueError, match="mask cannot stabilize"):
        algorithm2(beam_plant(N=4), np.zeros((4, 8), dtype=bool))
    with pytest.raises(ValueError, match="mask must have shape"):
        algorithm1(plant, np.ones((3, 2), dtype=bool))
