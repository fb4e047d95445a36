"""``softarm reproduce beam-hinf --quick`` (small N; N = 40 is the real run): every record is
re-derived from the gains the command saves, with python-control / slycot as the judge."""

import json

import control
import numpy as np
from softarm.beam.regulator import beam_plant
from softarm.experiments.beam_hinf import main
from softarm.synthesis.plant import tridiagonal_mask

N = 6


def test_quick_reproduce_records_match_the_saved_gains(tmp_path, capsys):
    rc = main(["--quick", "--N", str(N), "--max-iter", "4", "--qn-time", "2", "--json",
               "--out", str(tmp_path)])
    assert rc == 0
    records = json.loads(capsys.readouterr().out)
    synth = {r["algorithm"]: r for r in records if r["record_type"] == "synthesis"}
    assert {"algorithm_1", "algorithm_2", "algorithm_3", "algorithm_2_decay",
            "algorithm_1_pd_init", "algorithm_2_pd_init", "algorithm_3_pd_init"} <= set(synth)
    # Algorithms 1 and 2 keep their best iterate: never above their start
    for name in ("algorithm_1", "algorithm_2", "algorithm_1_pd_init", "algorithm_2_pd_init"):
        assert synth[name]["gamma_certified"] <= synth[name]["gamma_start"] * (1 + 1e-9)
    plant = beam_plant(N=N).reduced()
    mask = tridiagonal_mask(N)
    for name, r in synth.items():
        K = np.load(tmp_path / f"K_{name}.npy")
        assert K.shape == mask.shape and np.all(K[~mask] == 0), name
        Acl = plant.A + plant.B2 @ K
        poles = np.linalg.eigvals(Acl)
        cl = control.ss(Acl, plant.B1, plant.C1 + plant.D12 @ K, plant.D11)
        gamma = float(control.linfnorm(cl, tol=1e-10)[0])
        assert abs(r["gamma_certified"] / gamma - 1) < 1e-6, name
        assert abs(r["decay_rate_per_s"] + np.max(poles.real)) < 1e-6 * max(1, abs(poles).max())
        assert r["max_gain"] == np.max(np.abs(K))
        if r["gamma_lmi"] is not None:
            # with a decay constraint alpha the LMI certifies the plant A + alpha I
            a = r["decay_rate_constraint_per_s"]
            sh = control.ss(Acl + a * np.eye(len(Acl)), plant.B1, plant.C1 + plant.D12 @ K,
                            plant.D11)
            g_sh = float(control.linfnorm(sh, tol=1e-10)[0])
            assert g_sh <= r["gamma_lmi"] <= 1.05 * g_sh, name
        assert all(k == k.lower() for k in r)
    # the decay-rate constraint holds for the row that asks for it
    assert synth["algorithm_2_decay"]["decay_rate_per_s"] > 0.8
    for fig in ("fig_2_2_free_vibration.png", "fig_2_3_algorithm_1.png",
                "fig_2_4_algorithm_2.png", "fig_2_5_algorithm_3.png"):
        assert (tmp_path / fig).stat().st_size > 10_000
    assert json.loads((tmp_path / "beam_hinf.json").read_text()) == records
