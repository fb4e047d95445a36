"""The independent H-inf norm (Hamiltonian bisection) against python-control / slycot."""

import control
import numpy as np
import pytest
from softarm.synthesis.hinf_norm import hinf_norm, sigma_max

pytestmark = pytest.mark.usefixtures("single_thread_blas")



def _random_stable(rng, n, m, p, damping=0.1):
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + damping) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), \
        0.3 * rng.standard_normal((p, m))


@pytest.mark.parametrize("seed", range(6))
def test_matches_python_control_linfnorm(seed):
    rng = np.random.default_rng(seed)
    A, B, C, D = _random_stable(rng, 6 + seed, 2, 3, damping=0.02 + 0.1 * seed)
    ref, _ = control.linfnorm(control.ss(A, B, C, D), tol=1e-10)
    res = hinf_norm(A, B, C, D, rtol=1e-7)
    assert res.lower <= res.gamma
    assert res.gamma == pytest.approx(ref, rel=2e-7)
    plain = hinf_norm(A, B, C, D, rtol=1e-7, accelerate=False)
    assert plain.gamma == pytest.approx(ref, rel=2e-7)
    # the reported peak is attained
    s, _, _ = sigma_max(A, B, C, D, res.omega_peak)
    assert s == pytest.approx(res.lower, rel=1e-12)


def test_lightly_damped_resonance():
    # G = 1 / (s^2 + 2 zeta s + 1): peak 1 / (2 zeta sqrt(1 - zeta^2)) at sqrt(1 - 2 zeta^2)
    z = 1e-3
    A = np.array([[0.0, 1.0], [-1.0, -2 * z]])
    res = hinf_norm(A, np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)),
                    rtol=1e-9)
    assert res.gamma == pytest.approx(1 / (2 * z * np.sqrt(1 - z * z)), rel=1e-8)
    assert res.omega_peak == pytest.approx(np.sqrt(1 - 2 * z * z), rel=1e-6)


def test_unstable_system_raises():
    with pytest.raises(ValueError, match="not Hurwitz"):
        hinf_norm(np.array([[0.1]]), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)))


def test_shape_mismatch_raises():
    with pytest.raises(ValueError, match="inconsistent shapes"):
        hinf_norm(-np.eye(2), np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)))
