"""Rod figures: any section shape, no backend switch at import."""

import subprocess
import sys

import numpy as np
from softarm import presets
from softarm.plotting import section_outline, snapshots
from softarm.rod import Rod


def test_import_does_not_select_a_backend():
    code = ("import matplotlib; matplotlib.use('svg'); import softarm.plotting; "
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "svg"


def test_rectangular_outline_is_the_section():
    rod = Rod(length=0.045, N=4, width=0.011, height=0.0045, E=2e5, density=1346.8)
    o = section_outline(rod, rod.n_nodes)
    assert o.shape == (5, 5, 3)
    np.testing.assert_allclose(np.ptp(o[0, :, 0]), 0.011)
    np.testing.assert_allclose(np.ptp(o[0, :, 1]), 0.0045)
    r = section_outline(presets.hydrogel_arm(N=4), 5)
    np.testing.assert_allclose(np.hypot(r[0, :, 0], r[0, :, 1]), 0.003)


def test_snapshots_of_a_rectangular_rod(tmp_path):
    rod = Rod(length=0.045, N=8, width=0.011, height=0.0045, E=2e5, density=1346.8)
    p = np.zeros((2, 9, 3))
    p[:, :, 2] = rod.s
    R = np.broadcast_to(np.eye(3), (2, 9, 3, 3))
    snapshots(tmp_path / "s.png", [0.0, 1.0], p, R, rod)
    assert (tmp_path / "s.png").stat().st_size > 5_000
