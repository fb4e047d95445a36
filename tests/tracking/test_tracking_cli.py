"""The reproduction command runs and reports our NRMSE next to the published values."""

from __future__ import annotations

import json
import re

from softarm.experiments import cosserat_tracking


def test_quick_cases_json(tmp_path, capsys, shared):
    code = cosserat_tracking.main(["--quick", "--only", "cases", "--no-figures", "--json",
                                   "--out", str(tmp_path)])
    records = json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "cosserat_tracking.json").read_text()) == records
    main_rows = [r for r in records if r["arm"] == "hydrogel" and r["law"] == "inverse_dynamics"
                 and r["feedforward"] == "bdf" and r["start"] == "reference"]
    assert {r["component"] for r in main_rows} == {"u_x", "u_y", "u_z", "v_x", "v_y", "v_z"}
    # the published values, read from shared/ (not from the package's copy that the code reads)
    pub = json.loads((shared / "reference" / "seed_values.json").read_text())
    pub = pub["cosserat_tracking_ch3_1"]["reported_average_NRMSE_percent"]
    for r in main_rows:
        key = {"u_x": "bending_u_x", "u_y": "bending_u_y", "u_z": "torsion_u_z",
               "v_x": "shear_v_x", "v_y": "shear_v_y", "v_z": "extension_v_z"}[r["component"]]
        assert r["published_nrmse_percent"] == pub[key]
    # every number far from its published value carries a one-line reason, and only those
    for r in records:
        if r["converged"]:
            far = not 0.5 <= r["nrmse_percent"] / r["published_nrmse_percent"] <= 2.0
            assert bool(r["reason"]) == far, r
    for r in main_rows:
        assert r["converged"] and r["nrmse_percent"] < 1.0 < r["published_nrmse_percent"]
        # snake_case keys; "N" (number of intervals) is the dissertation's symbol
        assert all(re.fullmatch(r"[a-z0-9_]+", k) or k == "N" for k in r), sorted(r)
    assert code == 0
