"""The reproduction command runs and reports our NRMSE next to the published values."""

from __future__ import annotations

import json
import re

from softarm.experiments import cosserat_tracking


def test_quick_cases_json(tmp_path, capsys):
    code = cosserat_tracking.main(["--quick", "--only", "cases", "--no-figures", "--json",
                                   "--out", str(tmp_path)])
    records = json.loads(capsys.readouterr().out)
    assert json.loads((tmp_path / "cosserat_tracking.json").read_text()) == records
    main_rows = [r for r in records if r["arm"] == "hydrogel" and r["law"] == "inverse_dynamics"
                 and r["feedforward"] == "bdf" and r["start"] == "reference"]
    assert {r["component"] for r in main_rows} == {"u_x", "u_y", "u_z", "v_x", "v_y", "v_z"}
    published = {r["component"] + r["case"]: r["published_nrmse_percent"] for r in main_rows}
    assert sorted(published.values()) == [1.3, 4.54, 5.0, 5.3, 6.15, 6.3]
    for r in main_rows:
        assert r["converged"] and r["nrmse_percent"] < 1.0 < r["published_nrmse_percent"]
        # snake_case keys; "N" (number of intervals) is the dissertation's symbol
        assert all(re.fullmatch(r"[a-z0-9_]+", k) or k == "N" for k in r), sorted(r)
    assert code == 0
