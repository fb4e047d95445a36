"""The ``softarm`` command line.

Each subcommand lives in its own module and is imported only when it runs, so a missing optional
dependency of one command never breaks another. Every entry is ``"module:function"`` where the
function takes the remaining argv (list of str) and returns an exit code.
"""

from __future__ import annotations

import importlib
import logging
import os
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("softarm.experiments.demo:main",
             "the silicone arm of Section 3.3 tracking its references through the twin"),
    "validate": ("softarm.experiments.validate:main", "check the rod solver against known answers"),
    "sim-devices": ("softarm.hardware.commands:sim_devices_main", "start simulated lab devices"),
    "record": ("softarm.hardware.commands:record_main", "record an experiment from a scenario file"),
    "sweep": ("softarm.sweep.command:main", "run a parameter sweep / Monte-Carlo study on Dask"),
    "log": ("softarm.hardware.commands:log_main", "experiment log tools (recover a killed log)"),
    "twin": ("softarm.hardware.sim.twin_cli:main", "closed-loop digital twin of the rig"),
}

REPRODUCE: dict[str, tuple[str, str]] = {
    "cosserat-tracking": (
        "softarm.experiments.cosserat_tracking:main",
        "Section 3.1: inverse-dynamics configuration tracking (Figs. 3.2-3.6)",
    ),
    "beam-hinf": (
        "softarm.experiments.beam_hinf:main",
        "Section 2.1: tridiagonal H-infinity control of the beam (Figs. 2.2-2.5)",
    ),
    "manipulator": (
        "softarm.experiments.manipulator:main",
        "Section 2.2: 2-DOF hydrogel manipulator (Tables 2.2, 2.4)",
    ),
    "hydrogel-arm": (
        "softarm.experiments.hydrogel_arm:main",
        "Section 3.2: 16-SVA hydrogel arm (Tables 3.2, 3.3; Figs. 3.9-3.14; E11)",
    ),
    "silicone-arm": (
        "softarm.experiments.silicone_arm:main",
        "Section 3.3: Algorithm 5 on the silicone arm, simulation and twin (Table 3.5)",
    ),
}


def _usage() -> str:
    lines = ["usage: softarm <command> [options]", "", "commands:"]
    for name, (_, text) in COMMANDS.items():
        lines.append(f"  {name:<20s}{text}")
    lines.append(f"  {'reproduce <target>':<20s}regenerate a part of the dissertation:")
    for name, (_, text) in REPRODUCE.items():
        lines.append(f"      {name:<18s}{text}")
    lines.append(f"      {'all':<18s}every section above, then one report (index.html, report.json)")
    lines.append("")
    lines.append("Run 'softarm <command> --help' for the options of a command; "
                 "'softarm --version' prints the version.")
    return "\n".join(lines)


def _run(target: str, argv: list[str]) -> int:
    module_name, func_name = target.split(":")
    module = importlib.import_module(module_name)
    return int(getattr(module, func_name)(argv) or 0)


def _setup_logging() -> None:
    """Progress and diagnostics of every command go through ``logging`` to stderr, plain lines;
    $SOFTARM_LOG_LEVEL (e.g. WARNING) quiets them. A caller's own configuration wins."""
    level = os.environ.get("SOFTARM_LOG_LEVEL", "INFO").upper()
    logging.basicConfig(level=getattr(logging, level, logging.INFO), format="%(message)s",
                        stream=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    _setup_logging()
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    if argv[0] in ("-V", "--version"):
        from softarm import __version__

        print(f"softarm {__version__}")
        return 0
    cmd, rest = argv[0], argv[1:]
    if cmd == "reproduce":
        if not rest or rest[0] in ("-h", "--help"):
            print(_usage())
            return 0 if rest else 2
        target = rest[0]
        if target == "all":  # every section above, then one report (softarm.report)
            return _run("softarm.report.reproduce_all:main", rest[1:])
        if target not in REPRODUCE:
            print(f"softarm reproduce: unknown target {target!r}; "
                  f"choose one of {', '.join(REPRODUCE)}", file=sys.stderr)
            return 2
        return _run(REPRODUCE[target][0], rest[1:])
    if cmd not in COMMANDS:
        print(f"softarm: unknown command {cmd!r}; choose one of "
              f"{', '.join(list(COMMANDS) + ['reproduce'])}", file=sys.stderr)
        return 2
    return _run(COMMANDS[cmd][0], rest)


if __name__ == "__main__":
    sys.exit(main())
