"""Reference generators (3.23)-(3.28), errata E5/E6, user references and input validation."""

from __future__ import annotations

import numpy as np
import pytest
from softarm import presets
from softarm.control import TrackingController, references
from softarm.simulator import Simulator


@pytest.fixture
def rod():
    return presets.hydrogel_arm(tapered=True, N=20)


def test_bending_reference_is_3_23_3_24(rod):
    ref = references.bending(rod.s, rod.length)
    t = 17.0
    w = 2 * np.pi / 120
    r = ref.sample(t)
    k = np.arange(21)
    shape = np.where(k <= 10, rod.s / rod.length, (rod.s - rod.length) / rod.length)
    np.testing.assert_allclose(r.u[:, 0], 30 * shape * np.sin(w * t))
    np.testing.assert_allclose(r.u[:, 1], 40 * shape * np.cos(w * t))
    np.testing.assert_allclose(r.u_t[:, 0], 30 * shape * w * np.cos(w * t))
    np.testing.assert_allclose(r.u_tt[:, 1], -40 * shape * w**2 * np.cos(w * t))
    assert np.all(r.u[:, 2] == 0) and r.area_ratio is None


def test_shear_reference_uses_errata_e5_area_and_e6_frequency(rod):
    ref = references.shear(rod.s, rod.length)
    assert ref.omega == pytest.approx(1.0 / rod.length)  # 2 pi c / lambda with c = 1/(2 pi)
    assert 20 < ref.omega < 25  # "22 Hz" is rad/s (E6)
    r = ref.sample(1.0)  # t - 1 = 0: v_x = v_y = 4 sin(s/(L) w)
    np.testing.assert_allclose(r.v[:, 0], 4 * np.sin(ref.omega * rod.s / rod.length))
    np.testing.assert_allclose(r.v[:, 2], 1.0)
    np.testing.assert_allclose(r.area_ratio, 1 / np.linalg.norm(r.v, axis=1))
    assert r.area_ratio[0] == pytest.approx(1.0)  # no singularity where v_x = v_y = 0


def test_extension_reference_is_isovolumetric(rod):
    ref = references.extension(rod.s)
    r = ref.sample(60.0)
    np.testing.assert_allclose(r.v[:, 2], 0.5)
    np.testing.assert_allclose(r.area_ratio, 2.0)
    with pytest.raises(ValueError, match="positive"):
        references.extension(rod.s, mean=0.2, amplitude=0.25)


def test_controller_applies_the_area_update(rod):
    sim = Simulator(rod, dt=0.1)
    ctl = TrackingController(sim, references.extension(rod.s))
    ctl.step()
    vz = 0.75 + 0.25 * np.cos(2 * np.pi / 120 * 0.1)
    np.testing.assert_allclose(ctl.gain_matrices(8)["K_m1"], rod.density * rod.area()[4] / vz)


def test_function_and_array_references_match_the_generator(rod):
    gen = references.torsion(rod.s, rod.length)
    fref = references.FunctionReference(rod.s, u=lambda t, s: gen.sample(t).u)
    tt = np.linspace(0, 120, 2401)
    aref = references.ArrayReference(rod.s, tt, u=np.array([gen.sample(t).u for t in tt]))
    for r in (fref.sample(33.3), aref.sample(33.3)):
        g = gen.sample(33.3)
        np.testing.assert_allclose(r.u, g.u, atol=1e-3)
        np.testing.assert_allclose(r.u_t, g.u_t, atol=1e-3)
        np.testing.assert_allclose(r.u_tt, g.u_tt, atol=1e-3)


def test_user_references_reject_bad_shapes_and_nan(rod):
    nn = rod.n_nodes
    bad_shape = references.FunctionReference(rod.s, u=lambda t, s: np.zeros((nn, 2)))
    with pytest.raises(ValueError, match=r"u must have shape \(N\+1, 3\) = \(21, 3\)"):
        bad_shape.sample(0.0)
    nan = references.FunctionReference(rod.s, v=lambda t, s: np.full((nn, 3), np.nan))
    with pytest.raises(ValueError, match="NaN"):
        nan.sample(0.0)
    with pytest.raises(TypeError, match="callable"):
        references.FunctionReference(rod.s, u=np.zeros((nn, 3)))
    tt = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match=r"\(T, N\+1, 3\)"):
        references.ArrayReference(rod.s, tt, u=np.zeros((5, nn - 1, 3)))
    arr = np.zeros((5, nn, 3))
    arr[2, 3, 1] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        references.ArrayReference(rod.s, tt, u=arr)
    with pytest.raises(ValueError, match="increasing"):
        references.ArrayReference(rod.s, tt[::-1], u=np.zeros((5, nn, 3)))
    # the wrong number of nodes for the rod
    sim = Simulator(rod, dt=0.1)
    other = presets.hydrogel_arm(N=10)
    with pytest.raises(ValueError, match="nodes"):
        TrackingController(sim, references.bending(other.s, other.length))
    ctl = TrackingController(sim, references.bending(rod.s, rod.length))
    with pytest.raises(ValueError, match="p1"):
        ctl.set_gains(p1=np.ones(nn + 1))
    with pytest.raises(ValueError, match="v2"):
        ctl.set_gains(v2=-1.0)


def test_core_rejects_bad_reference_arrays(rod):
    sim = Simulator(rod, dt=0.1)
    ctl = TrackingController(sim, references.constant(rod.s))
    z = np.zeros((rod.n_nodes, 3))
    bad = z.copy()
    bad[4, 0] = np.nan
    with pytest.raises(Exception, match="node 4"):
        ctl._c.set_reference(z, bad, z, z, z, z)
    with pytest.raises(Exception, match="shape"):
        ctl._c.set_reference(z[:-1], z, z, z, z, z)
