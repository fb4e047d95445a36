"""Recorded runs save, load back to the same values and plot."""

import numpy as np
import pytest
from softarm import presets
from softarm.control import TrackingController, references
from softarm.control.controller import TrackingResult
from softarm.simulator import Simulator


@pytest.fixture(scope="module")
def tracking_result():
    rod = presets.hydrogel_arm(N=10)
    sim = Simulator(rod, dt=0.1, gravity=(0, 0, -9.81))
    ctl = TrackingController(sim, references.bending(rod.s, rod.length))
    ctl.start()
    return ctl.run(0.5)


@pytest.mark.parametrize("suffix", [".npz", ".h5"])
def test_tracking_result_round_trip(tmp_path, tracking_result, suffix):
    path = tracking_result.save(tmp_path / f"run{suffix}")
    back = TrackingResult.load(path)
    for name in ("t", "u", "u_ref", "p", "R", "area", "tip_force"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tracking_result, name))
    assert back.wall_time_s == tracking_result.wall_time_s
    assert back.u.shape == (6, 11, 3)


def test_load_refuses_another_class_and_format(tmp_path, tracking_result):
    path = tmp_path / "x.npz"
    np.savez(path, __class__=np.array("Trajectory"), t=np.zeros(2))
    with pytest.raises(ValueError, match="holds a Trajectory, not a TrackingResult"):
        TrackingResult.load(path)
    with pytest.raises(ValueError, match=r"\.npz or \.h5"):
        tracking_result.save(tmp_path / "run.csv")


def test_plot_writes_a_figure(tmp_path, tracking_result):
    tracking_result.plot(tmp_path / "run.png", fields=["u", "v"])
    assert (tmp_path / "run.png").stat().st_size > 10_000


def test_trajectory_round_trip_and_tip_pose(tmp_path):
    from softarm.simulator import Trajectory, quaternion_wxyz

    rod = presets.hydrogel_arm(N=10)
    sim = Simulator(rod, dt=0.1, gravity=(0, 0, -9.81))
    traj = sim.run(n_steps=3)
    back = Trajectory.load(traj.save(tmp_path / "traj.npz"))
    np.testing.assert_array_equal(back["p"], traj["p"])
    np.testing.assert_array_equal(back.kinetic_energy, traj.kinetic_energy)
    p, q = back.tip_pose
    assert p.shape == (4, 3) and q.shape == (4, 4)
    # a rotation by angle a about y: (cos a/2, 0, sin a/2, 0) in (w, x, y, z)
    a = 0.7
    Ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    np.testing.assert_allclose(quaternion_wxyz(Ry), [np.cos(a / 2), 0, np.sin(a / 2), 0], atol=1e-12)
    np.testing.assert_allclose(sim.tip_pose[1], quaternion_wxyz(sim.tip_rotation))
