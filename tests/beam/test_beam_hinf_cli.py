"""Smoke test of ``softarm reproduce beam-hinf --quick`` (small N; N = 40 is the real run)."""

import json

from softarm.experiments.beam_hinf import main
from softarm.reference import section


def test_quick_reproduce_writes_records_and_figures(tmp_path, capsys):
    rc = main(["--quick", "--N", "6", "--max-iter", "4", "--qn-time", "2", "--json",
               "--out", str(tmp_path)])
    assert rc == 0
    records = json.loads(capsys.readouterr().out)
    synth = {r["algorithm"]: r for r in records if r["record_type"] == "synthesis"}
    published = section("beam_hinf_ch2_1")["reported_gamma"]
    for name in ("algorithm_1", "algorithm_2", "algorithm_3"):
        assert synth[name]["gamma_published"] == published[name]
    for r in synth.values():
        assert r["structure_exact"] is True
        assert r["gamma_certified"] >= r["gamma_floor_norm_d11"] - 1e-9
        assert all(k == k.lower() for k in r)
    assert synth["algorithm_2_decay"]["decay_rate_per_s"] > 0.8
    for fig in ("fig_2_2_free_vibration.png", "fig_2_3_algorithm_1.png",
                "fig_2_4_algorithm_2.png", "fig_2_5_algorithm_3.png"):
        assert (tmp_path / fig).stat().st_size > 10_000
    assert json.loads((tmp_path / "beam_hinf.json").read_text()) == records
