"""Closed-loop behaviour of the tracking controller: (3.18) decay, gains (3.11), the four cases."""

from __future__ import annotations

import numpy as np
import pytest
from softarm import metrics, presets
from softarm.control import TrackingController, references
from softarm.control.error_dynamics import bdf2_error_decay
from softarm.simulator import Simulator


def _sim(rod, dt=0.1, water=True):
    if water:
        return Simulator(rod, dt=dt, gravity=(0, 0, -9.81), fluid_density=presets.WATER_DENSITY,
                         drag=presets.hydrogel_drag_coefficient())
    return Simulator(rod, dt=dt, gravity=(0, 0, -9.81))


def test_static_reference_error_obeys_discretized_3_18_per_component():
    # N = 40: the remaining mismatch is the RK4 truncation of the rotation coupling in arc
    # length, relative 3e-7 here and falling as ds^4 (8e-6 at N = 20, 3e-8 at N = 80)
    rod = presets.hydrogel_arm(tapered=True, N=40)
    sim = _sim(rod)
    # a static reference touching all six components
    v = np.tile([0.05, -0.03, 1.1], (rod.n_nodes, 1))
    u = np.outer(rod.s / rod.length, [12.0, -8.0, 20.0])
    ctl = TrackingController(sim, references.constant(rod.s, v=v, u=u))
    ctl.start(at_reference=False)  # straight rod at rest: e(0) = reference - undeformed
    n = 40
    res = ctl.run(n * sim.dt)
    j = 24
    kv, kp = ctl.closed_loop_gains(j)
    err = np.concatenate([res.v_ref - res.v, res.u_ref - res.u], axis=2)[1:, j, :]  # (T, 6)
    e0 = np.concatenate([v[j] - [0, 0, 1], u[j]])
    for c in range(6):
        pred = bdf2_error_decay(e0[c], kv[c], kp[c], sim.dt, n)
        np.testing.assert_allclose(err[:, c], pred, rtol=0, atol=1e-6 * abs(e0[c]))
    # it decays: a tenth of the continuous slow time constant has passed many times over
    assert np.all(np.abs(err[-1]) < np.abs(e0))


def test_error_decay_matches_continuous_3_18_at_small_dt():
    rod = presets.hydrogel_arm(tapered=False, N=10)
    dt = 0.005
    sim = _sim(rod, dt=dt)
    u = np.outer(rod.s / rod.length, [0.0, 10.0, 0.0])
    ctl = TrackingController(sim, references.constant(rod.s, u=u))
    ctl.start(at_reference=False)
    res = ctl.run(1.0)
    kv, kp = ctl.closed_loop_gains(5)
    # overdamped roots of lambda^2 + kv lambda + kp = 0; e(0) = e0, e_t(0) = 0
    l1, l2 = np.roots([1.0, kv[4], kp[4]])
    t = res.t
    e0 = u[5, 1]
    exact = e0 * (l2 * np.exp(l1 * t) - l1 * np.exp(l2 * t)) / (l2 - l1)
    err = res.u_ref[:, 5, 1] - res.u[:, 5, 1]
    np.testing.assert_allclose(err[20:], exact[20:], rtol=5e-3)


def test_gains_follow_3_11_and_scale_with_the_cross_section():
    rod = presets.hydrogel_arm(tapered=True, N=20)
    sim = _sim(rod)
    ctl = TrackingController(sim, references.constant(rod.s), v1=2.0, p1=0.5, v2=3.0, p2=4.0)
    core_model = sim.model
    area = rod.area()
    for j in (0, 7, 20):
        g = ctl.gain_matrices(2 * j)
        sec = core_model.section(2 * j)
        np.testing.assert_allclose(g["K_m1"], rod.density * area[j])
        np.testing.assert_allclose(g["K_m2"], rod.density * np.asarray(sec["inertia"]))
        np.testing.assert_allclose(g["K_v1"], 2.0 * np.asarray(sec["b_se"]))
        np.testing.assert_allclose(g["K_p1"], 0.5 * np.asarray(sec["k_se"]))
        np.testing.assert_allclose(g["K_v2"], 3.0 * np.asarray(sec["b_bt"]))
        np.testing.assert_allclose(g["K_p2"], 4.0 * np.asarray(sec["k_bt"]))
    # tapered: K_m1 ~ r^2, K_m2 ~ r^4 from node to node, K' of (3.19) independent of the size
    g0, g1 = ctl.gain_matrices(0), ctl.gain_matrices(2 * 20)
    ratio = (rod.radius[20] / rod.radius[0]) ** 2
    np.testing.assert_allclose(g1["K_m1"] / g0["K_m1"], ratio)
    np.testing.assert_allclose(g1["K_m2"] / g0["K_m2"], ratio**2)
    kv0, kp0 = ctl.closed_loop_gains(0)
    kv1, kp1 = ctl.closed_loop_gains(20)
    np.testing.assert_allclose(kv0, kv1)
    np.testing.assert_allclose(kp0, kp1)
    # an area update (3.27)/(3.28) rescales the gains of the current section
    sim.set_area(0.5 * area)
    ctl.step()
    np.testing.assert_allclose(ctl.gain_matrices(14)["K_m1"], 0.5 * rod.density * area[7])


CASES = {
    "bending": (True, 120.0, [("u", 0), ("u", 1)]),
    "torsion": (True, 120.0, [("u", 2)]),
    "shear": (False, 12.0, [("v", 0), ("v", 1)]),
    "extension": (True, 120.0, [("v", 2)]),
}


def _ref(case, rod):
    return {"bending": lambda: references.bending(rod.s, rod.length),
            "torsion": lambda: references.torsion(rod.s, rod.length),
            "shear": lambda: references.shear(rod.s, rod.length),
            "extension": lambda: references.extension(rod.s)}[case]()


@pytest.mark.parametrize("case", list(CASES))
def test_each_case_tracks_below_one_percent_at_table_3_1_settings(case):
    tapered, duration, comps = CASES[case]
    rod = presets.hydrogel_arm(tapered=tapered)  # N = 80
    sim = _sim(rod, dt=0.1)
    ctl = TrackingController(sim, _ref(case, rod))
    with pytest.raises(ValueError, match="already has"):
        TrackingController(sim, _ref(case, rod))
    ctl.start()
    res = ctl.run(duration)
    for field, i in comps:
        val = metrics.node_nrmse_percent(getattr(res, field)[:, :, i],
                                         getattr(res, field + "_ref")[:, :, i])
        assert val < 1.0, (case, field, i, val)


def test_literal_law_applies_the_printed_bracket():
    rod = presets.hydrogel_arm(tapered=False, N=10)
    sim = _sim(rod)
    u = np.outer(rod.s / rod.length, [0.0, 10.0, 0.0])
    ctl = TrackingController(sim, references.constant(rod.s, u=u), law="literal", p2=2.0)
    ctl.start(at_reference=False)
    ctl.step()
    g = ctl.gain_matrices(2 * 6)
    R = sim.R[6]
    ut = sim.u_t[6]
    expected = R @ (g["K_v2"] * (0 - ut) + g["K_p2"] * (u[6] - sim.u[6]))  # l_l = l_e = 0
    np.testing.assert_allclose(ctl._c.l_a[6], expected, rtol=1e-9, atol=1e-15)


def test_failed_segments_get_no_actuation_and_healthy_ones_do():
    rod = presets.hydrogel_arm(tapered=True, N=16)
    sim = _sim(rod)
    ctl = TrackingController(sim, references.bending(rod.s, rod.length))
    ctl.set_failed_segments([2, 5])
    failed = np.isin(ctl.segments, [2, 5])
    assert failed.sum() == 4
    np.testing.assert_array_equal(ctl.active, (~failed).astype(float))
    ctl.start()
    res = ctl.run(1.0)
    assert np.all(res.f_a[1:, failed] == 0) and np.all(res.l_a[1:, failed] == 0)
    assert np.all(np.linalg.norm(res.l_a[1:, ~failed], axis=2).max(axis=0) > 0)
    with pytest.raises(ValueError, match="segment"):
        ctl.set_failed_segments([8])
    with pytest.raises(ValueError, match="node"):
        ctl.set_failed_nodes([17])


@pytest.mark.parametrize("case", list(CASES))
def test_silicone_arm_tracks_below_one_percent(case):
    from softarm.experiments.cosserat_tracking import component_nrmse, run_case

    _ctl, res = run_case("silicone", case)  # Table 3.1 literal (E3), in air, N = 80, dt = 0.1 s
    for field, i in CASES[case][2]:
        assert component_nrmse(res, field, i) < 1.0, (case, field, i)
