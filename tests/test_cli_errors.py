"""Every bad argument: one line on stderr naming it and what is allowed, exit status 2."""

import pytest
from softarm import cli

CASES = [
    (["demo", "--duration", "-5"], "--duration: must be > 0"),
    (["demo", "--duration", "nan"], "--duration: expected a finite number"),
    (["demo", "--dt", "0"], "unrecognized arguments: --dt 0"),
    (["demo", "--rate", "0"], "--rate: must be in [1.0, 1000.0]"),
    (["reproduce", "beam-hinf", "--N", "0"], "--N: must be an integer >= 2"),
    (["reproduce", "beam-hinf", "--N", "ten"], "--N: expected an integer"),
    (["reproduce", "beam-hinf", "--alpha", "0"], "--alpha: must be in (0.0, 1.0]"),
    (["reproduce", "beam-hinf", "--bc", "pinned"], "--bc: invalid choice"),
    (["reproduce", "manipulator", "--draws", "-1"], "--draws: must be an integer >= 0"),
    (["reproduce", "silicone-arm", "--jobs", "0"], "--jobs: must be an integer >= 1"),
    (["reproduce", "hydrogel-arm", "--bogus"], "unrecognized arguments: --bogus"),
    (["reproduce", "cosserat-tracking", "--only", "everything"], "--only: invalid choice"),
    (["reproduce", "all", "--tolerance", "-1"], "--tolerance: must be in [0.0, 10.0]"),
    (["sim-devices", "--mocap-rate", "0"], "--mocap-rate: must be > 0"),
    (["sim-devices", "--n-pressure", "0"], "--n-pressure: must be an integer >= 1"),
    (["sim-devices", "--command-port", "70000"], "--command-port: must be a port in [0, 65535]"),
    (["sim-devices", "--natnet-version", "5.0"], "--natnet-version: invalid choice"),
    (["record", "--duration", "0"], "--duration: must be > 0"),
    (["twin", "--duration", "-1"], "--duration: must be > 0"),
    (["sweep", "spec.toml", "--workers", "0"], "--workers: must be an integer >= 1"),
    (["validate", "--bogus"], "unrecognized arguments: --bogus"),
]


@pytest.mark.parametrize("argv, message", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_argument_is_one_line_and_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err      # no usage block, no traceback
    assert err.startswith("softarm "), err


def test_unknown_command_and_target_exit_2(capsys):
    assert cli.main(["frobnicate"]) == 2
    assert cli.main(["reproduce", "everything"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "choose one of" in err[0] and "choose one of" in err[1]
