"""The command line: dispatch, help, errors, and the validate command's JSON."""

import json
import subprocess
import sys

from softarm import cli


def _run(*args):
    return subprocess.run([sys.executable, "-m", "softarm.cli", *args], check=False,
                          capture_output=True,
                          text=True, timeout=300)


def test_help_lists_every_command(capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in list(cli.COMMANDS) + list(cli.REPRODUCE):
        assert name in out


def test_unknown_command_names_the_choices(capsys):
    assert cli.main(["frobnicate"]) == 2
    assert "validate" in capsys.readouterr().err
    assert cli.main(["reproduce", "nothing"]) == 2
    assert "beam-hinf" in capsys.readouterr().err


def test_validate_json_rows_pass():
    res = _run("validate", "--quick", "--json")
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert len(rows) >= 15
    assert {"case", "expected", "computed", "rel_error", "pass"} <= set(rows[0])
    assert all(r["pass"] for r in rows)


def test_demo_writes_log_and_figures(tmp_path):
    """The silicone-arm demo through the twin (virtual clock, 2 s of one reference)."""
    res = _run("demo", "--quick", "--duration", "2.0", "--only", "bending_y", "--out",
               str(tmp_path), "--no-progress")
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["runs"]) == 1 and "fault" not in summary["runs"][0]
    assert summary["runs"][0]["cycles"] == 120
    from softarm.run_result import RunResult  # noqa: F401 - the log is an MCAP file
    from mcap.reader import make_reader

    with open(tmp_path / "demo_bending_y.mcap", "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert {"/silicone/measurement", "/silicone/command", "/silicone/reference"} <= topics
    assert (tmp_path / "snapshots_bending_y_twin_virtual.png").stat().st_size > 10_000
    assert (tmp_path / "fig_3_19_bending_y.png").stat().st_size > 10_000
