"""Algorithms 1-3 must do what their definitions say, each checked so that a broken variant fails.

Answers not computed by the algorithms themselves: the closed-loop norm from python-control /
slycot (``control.linfnorm``), the LMI (2.10) assembled here from the plant matrices, the
definitions of the damped update (Algorithm 2, line 5) and of the step bounds (2.12)-(2.13).
The start is the Section 2.1.4 initialization of the N = 5 printed beam; the unstructured
optimum of that problem is 1 (Errata E4, ``test_unstructured_optimum_is_a_lower_bound``), so
``init.gamma - 1`` is the gap an algorithm can close.
"""

import control
import numpy as np
import pytest
from softarm.beam.regulator import beam_plant
from softarm.synthesis.bmi import algorithm1, algorithm2, algorithm3, initialize
from softarm.synthesis.plant import tridiagonal_mask

pytestmark = pytest.mark.usefixtures("single_thread_blas")

N = 5


@pytest.fixture(scope="module")
def beam():
    return beam_plant(N=N)


@pytest.fixture(scope="module")
def init(beam):
    return initialize(beam, tridiagonal_mask(N), rows_per_round=1)


def _slycot_norm(plant, K):
    p = plant.reduced()
    sys = control.ss(p.A + p.B2 @ K, p.B1, p.C1 + p.D12 @ K, p.D11)
    return float(control.linfnorm(sys, tol=1e-10)[0])


def _lmi_2_10(plant, P, K, gamma):
    """(2.10) written out from the plant matrices (not via softarm.synthesis.lmi)."""
    p = plant.reduced()
    Acl, Ccl = p.A + p.B2 @ K, p.C1 + p.D12 @ K
    nw, nz = p.B1.shape[1], p.C1.shape[0]
    M = np.block([[Acl.T @ P + P @ Acl, P @ p.B1, Ccl.T],
                  [p.B1.T @ P, -gamma * np.eye(nw), p.D11.T],
                  [Ccl, p.D11, -gamma * np.eye(nz)]])
    return 0.5 * (M + M.T)


# share of the gap init.gamma - 1 each algorithm must close in 8 iterations; measured at N = 5:
# Algorithm 1 closes 15 %, 2 (alpha 0.5) 7.3 %, 3 (eps1 0.5) 10 %. With the minimal Riccati
# P-step (which locks the K-step) they close 3.5 %, 3.6 % and 2.3 %; with no iteration 0 %.
GAP_SHARE = {"algorithm1": 0.10, "algorithm2": 0.05, "algorithm3": 0.05}


@pytest.mark.parametrize("algo", [algorithm1, algorithm2, algorithm3])
def test_algorithm_descends_from_its_start_and_is_certified(beam, init, algo):
    mask = tridiagonal_mask(N)
    res = algo(beam, mask, init=init, max_iter=8)
    assert 1 <= res.iterations <= 8
    target = init.gamma - GAP_SHARE[algo.__name__] * (init.gamma - 1.0)
    assert res.gamma_certified <= target, (res.gamma_certified, init.gamma)
    # the reported norm is the closed-loop norm of the returned gain (slycot), and the
    # reported LMI level is a certificate for it that is not loose: (2.10) holds at gamma_lmi
    # with the returned P, and gamma_lmi is within a few P-step margins of the norm
    assert res.gamma_certified == pytest.approx(_slycot_norm(beam, res.K), rel=1e-6)
    assert np.max(np.linalg.eigvalsh(_lmi_2_10(beam, res.P, res.K, res.gamma_lmi))) < 0
    assert np.min(np.linalg.eigvalsh(res.P)) > 0
    assert res.gamma_certified <= res.gamma_lmi <= 1.05 * res.gamma_certified
    # the LMI cannot hold much below the norm: a P certifying gamma < norm does not exist
    assert np.max(np.linalg.eigvalsh(_lmi_2_10(beam, res.P, res.K,
                                                0.999 * res.gamma_certified))) > 0
    # the gain follows the mask and uses it (every free entry non-zero)
    assert np.all(res.K[~mask] == 0) and np.all(res.K[mask] != 0)
    # the recorded per-iteration norms are the P-step norms, one per iteration
    p_steps = [h["gamma"] for h in res.history[len(init.history):] if h["step"] == "P"]
    assert len(p_steps) == res.iterations


def test_algorithm2_damps_the_gain_update_by_alpha(beam, init):
    """Line 5: K_1 = K_0 + alpha (K_step - K_0); the K-step from (K_0, P_0) is alpha-free."""
    mask = tridiagonal_mask(N)
    full = algorithm2(beam, mask, init=init, alpha=1.0, max_iter=1)
    half = algorithm2(beam, mask, init=init, alpha=0.5, max_iter=1)
    assert full.iterations == half.iterations == 1
    assert np.max(np.abs(full.K - init.K)) > 0.1                  # the K-step moves K
    np.testing.assert_allclose(half.K, init.K + 0.5 * (full.K - init.K), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("iterations", [1, 3])
def test_algorithm3_respects_both_step_bounds(beam, init, iterations):
    mask = tridiagonal_mask(N)
    eps1, eps2 = 0.01, 0.01
    res = algorithm3(beam, mask, init=init, eps1=eps1, eps2=eps2, max_iter=iterations,
                     tol=0.0)
    assert res.iterations == iterations
    # (2.12) and (2.13), entry-wise, accumulated over the iterations
    assert np.max(np.abs(res.K - init.K)) <= iterations * eps1 * (1 + 1e-9)
    assert np.max(np.abs(res.P - init.P)) <= iterations * eps2 * (1 + 1e-9)
    # and the bound is active: an unbounded step moves K by far more than eps1
    free = algorithm1(beam, mask, init=init, max_iter=1)
    assert np.max(np.abs(free.K - init.K)) > 10 * eps1
    assert res.gamma_certified < init.gamma
