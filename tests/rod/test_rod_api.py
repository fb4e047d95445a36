"""Rod description, simulator API, presets and input validation."""

import numpy as np
import pytest
from softarm import presets
from softarm._native import ConvergenceError
from softarm.rod import Rod
from softarm.simulator import Simulator


def test_invalid_rods_name_the_parameter():
    with pytest.raises(ValueError, match=r"\bN\b.*integer >= 4"):
        Rod(length=1.0, N=1, radius=0.01, E=1e6, density=1000).model()
    with pytest.raises(ValueError, match=r"^length must be positive"):
        Rod(length=-1.0, N=10, radius=0.01, E=1e6, density=1000).model()
    with pytest.raises(ValueError, match=r"^E must be positive"):
        Rod(length=1.0, N=10, radius=0.01, E=0.0, density=1000).model()
    with pytest.raises(ValueError, match=r"^density must be positive"):
        Rod(length=1.0, N=10, radius=0.01, E=1e6, density=-5).model()
    with pytest.raises(ValueError, match="radius"):
        Rod(length=1.0, N=10, radius=np.full(5, 0.01), E=1e6, density=1000).model()
    with pytest.raises(ValueError, match="radius"):
        Rod(length=1.0, N=10, radius=np.nan, E=1e6, density=1000).model()
    with pytest.raises(ValueError, match="u_star"):
        Rod(length=1.0, N=10, radius=0.01, E=1e6, density=1000, u_star=np.zeros((4, 3))).model()


def test_invalid_simulator_arguments():
    rod = presets.hydrogel_arm(N=10)
    with pytest.raises(ValueError, match="dt"):
        Simulator(rod, dt=0.0)
    with pytest.raises(ValueError, match="alpha"):
        Simulator(rod, dt=0.1, alpha=0.5)
    sim = Simulator(rod, dt=0.1)
    with pytest.raises(ValueError, match="gravity"):
        sim.gravity = (0.0, np.nan, 0.0)
    with pytest.raises(ValueError, match="force"):
        sim.set_distributed_load(force=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="duration"):
        sim.run()


def test_failed_step_raises_and_keeps_state():
    rod = presets.steel_cantilever(N=10)
    sim = Simulator(rod, dt=2e-3, solver="shooting")
    sim.step()
    t, p = sim.time, sim.p.copy()
    sim.tip_force = (1e9, 0.0, 0.0)
    with pytest.raises(ConvergenceError, match="did not converge"):
        sim.step()
    assert sim.time == t
    np.testing.assert_array_equal(sim.p, p)


def test_shapes_and_tip_pose():
    rod = presets.hydrogel_arm(N=20)
    sim = Simulator(rod, dt=0.1, gravity=(0, 0, -9.81))
    traj = sim.run(n_steps=3, record=("p", "R", "v"))
    assert traj["p"].shape == (4, 21, 3)
    assert traj["R"].shape == (4, 21, 3, 3)
    np.testing.assert_allclose(sim.tip_position, sim.p[-1])
    np.testing.assert_allclose(sim.tip_rotation @ sim.tip_rotation.T, np.eye(3), atol=1e-9)


def test_precurved_rod_has_circular_rest_shape():
    k, L = 2.0, 1.0
    rod = Rod(length=L, N=40, radius=0.01, E=1e7, density=1000, u_star=(0.0, k, 0.0))
    sim = Simulator(rod, dt=0.01)
    np.testing.assert_allclose(sim.tip_position, [(1 - np.cos(k * L)) / k, 0, np.sin(k * L) / k],
                               atol=1e-9)


def test_rectangular_section_shear_coefficient_is_cowpers():
    rod = Rod(length=1.0, N=10, width=0.02, height=0.01, E=1e7, density=1000, poisson=0.3)
    m = rod.model()
    nu = 0.3
    assert m.shear_coefficient == pytest.approx(10 * (1 + nu) / (12 + 11 * nu))  # Cowper 1966
    sec = m.section(0)
    assert sec["area"] == pytest.approx(2e-4)
    assert sec["inertia"][0] == pytest.approx(0.02 * 0.01**3 / 12)


def test_table_3_1_presets_have_the_table_geometry(shared):
    """The presets' rods against Table 3.1 read from shared/ (not the package's copy), checked
    through the built model: the mass of a linearly tapered cone (frustum) and the bending
    stiffness of the base section, both computed here from the table's numbers."""
    import json

    t = json.loads((shared / "reference" / "seed_values.json").read_text())
    t = t["cosserat_tracking_ch3_1"]["table_3_1"]
    for rod, scale, E, rho in (
            (presets.hydrogel_arm(), 1.0, t["E_hydrogel_Pa"], t["rho_hydrogel_kg_m3"]),
            (presets.silicone_table_3_1_literal(), 10.0, t["E_silicone_Pa"],
             t["rho_silicone_kg_m3"])):
        L, r1, r2 = scale * t["L_m"], scale * t["r_proximal_m"], scale * t["r_distal_m"]
        assert rod.N == t["N_nodes"] and rod.E == E
        m = rod.model()
        areas = np.array([m.section(2 * j)["area"] for j in range(rod.n_nodes)])  # point 2j = node j
        mass = rho * np.trapezoid(areas, rod.s)       # trapezoid over the nodes, O(ds^2)
        frustum = rho * np.pi * L * (r1**2 + r1 * r2 + r2**2) / 3
        assert mass == pytest.approx(frustum, rel=1e-3)
        assert E * m.section(0)["inertia"][0] == pytest.approx(E * np.pi * r1**4 / 4, rel=1e-12)
        assert rod.s[-1] == pytest.approx(L, rel=1e-12)


def test_area_change_scales_stiffness():
    rod = Rod(length=0.1, N=10, radius=0.01, E=1e6, density=1000)
    sim = Simulator(rod, dt=0.01)
    F = 0.01
    sim.tip_force = (0, 0, F)
    sim.solve_static()
    d1 = sim.tip_position[2] - 0.1
    sim.set_area(2 * rod.area())
    sim.solve_static()
    d2 = sim.tip_position[2] - 0.1
    assert d2 == pytest.approx(d1 / 2, rel=1e-6)


def test_hydrogel_arm_in_water_runs_and_sags_down():
    rod = presets.hydrogel_arm(N=40).with_(base_rotation=presets.horizontal_base())
    sim = Simulator(rod, dt=0.1, gravity=(0, 0, -9.81), fluid_density=presets.WATER_DENSITY,
                    drag=presets.hydrogel_drag_coefficient())
    traj = sim.run(duration=3.0, record=("p",))
    assert traj.tip_position[-1, 2] < -1e-4  # sinks: rho 1300 > water
    assert np.all(np.isfinite(traj["p"]))


def test_jacobian_options_agree_and_bad_name_is_rejected():
    # Both Jacobian models converge to the same tolerance: the trajectories agree to it.
    tips = []
    for jac in ("fresh", "broyden"):
        sim = Simulator(presets.steel_cantilever(N=20), dt=2e-3, solver="shooting", jacobian=jac,
                        gravity=(-9.81, 0.0, 0.0), tip_mass=0.02)
        sim.run(n_steps=100)
        tips.append(sim.tip_position)
        rep = sim.native.last_report
        if jac == "fresh":
            assert rep["lane_passes"] >= 1  # the difference Jacobian comes from lane passes
    np.testing.assert_allclose(tips[0], tips[1], atol=1e-8)
    with pytest.raises(ValueError, match="jacobian"):
        Simulator(presets.steel_cantilever(N=10), dt=2e-3, jacobian="newton")
