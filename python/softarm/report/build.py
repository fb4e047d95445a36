"""Assemble the reproduction report from the saved section runs (no recomputation).

:func:`build_report` reads ``DIR/sections/*/run.json`` and ``records.json``, pairs published and
our numbers (:mod:`softarm.report.compare`), lists each section's figures with the dissertation's
figure number and caption, finds the errata tests, and returns flat records; :mod:`render`
writes them as ``report.json``, ``index.html`` and ``report.md``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from pathlib import Path

from softarm.report import captions, compare, errata, sections

_VERSION_PACKAGES = ("numpy", "scipy", "matplotlib", "cvxpy", "control", "dask", "distributed",
                     "pyarrow")


def machine_record(root: str) -> dict:
    """Machine, versions and the source revision, as one flat record."""
    from importlib import metadata

    import softarm

    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), "")
    except OSError:
        pass
    try:
        with open("/proc/loadavg") as fh:
            load = float(fh.read().split()[0])
    except OSError:
        load = None
    rec = {"record": "run", "generated_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "host": platform.node(), "platform": platform.platform(), "cpu": cpu,
           "cpu_count": os.cpu_count(), "loadavg_1min_at_build": load,
           "python_version": platform.python_version(), "softarm_version": softarm.__version__}
    for pkg in _VERSION_PACKAGES:
        try:
            rec[f"{pkg}_version"] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            rec[f"{pkg}_version"] = None
    src = Path(softarm.__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "-C", str(src), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10, check=False)
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=False)
        rec["git_commit"] = (rev.stdout.strip() + ("+modified" if dirty.stdout.strip() else "")) \
            if rev.returncode == 0 else None
    except (OSError, subprocess.TimeoutExpired):
        rec["git_commit"] = None
    meta = os.path.join(root, "all.json")
    if os.path.exists(meta):
        with open(meta) as fh:
            rec.update({k: v for k, v in json.load(fh).items() if k not in rec})
    return rec


def tests_dir() -> str | None:
    """The repository's tests/ folder beside the package source (None if not a checkout)."""
    import softarm

    d = Path(softarm.__file__).resolve().parents[2] / "tests"
    return str(d) if d.is_dir() else None


def errata_records(root: str, run_tests: bool) -> list[dict]:
    """One record per erratum with the tests that check it (and their outcome if run)."""
    tdir = tests_dir()
    found = errata.find_tests(tdir) if tdir else {e: [] for e in errata.ERRATA}
    outcomes: dict[str, str] = {}
    if run_tests and tdir:
        ids = sorted({n for v in found.values() for n in v})
        outcomes = errata.run_tests(ids, str(Path(tdir).parent), os.path.join(root, "errata_tests.xml"))
    out = []
    for e, summary in errata.ERRATA.items():
        tests = found[e]
        states = [outcomes.get(t) for t in tests]
        if not tests:
            status = "no test found"
        elif not run_tests or not tdir:
            status = "not run"
        elif all(s == "passed" for s in states):
            status = "passed"
        else:
            status = "; ".join(sorted({s or "not run" for s in states}))
        out.append({"record": "erratum", "erratum": e, "summary": summary,
                    "tests": "; ".join(tests), "test_outcomes": "; ".join(
                        f"{t.rsplit('::', 1)[-1]}: {outcomes.get(t, 'not run')}" for t in tests),
                    "status": status})
    return out


def build_report(root: str, registered: list[str], tolerance: float = compare.DEFAULT_TOLERANCE,
                 run_errata_tests: bool = True) -> list[dict]:
    """Every report record (run, section, comparison, validation, figure, erratum)."""
    recs: list[dict] = [machine_record(root)]
    for name in sections.ordered_sections(registered):
        info = sections.KNOWN.get(name)
        head = {"record": "section", "section": name,
                "dissertation_section": info.number if info else None,
                "title": info.title if info else name, "doc": info.doc if info else None}
        run, records = sections.load_section(name, root)
        if name not in registered:
            recs.append({**head, "status": "missing",
                         "note": "not registered in 'softarm reproduce' on this build"})
            continue
        if run is None:
            recs.append({**head, "status": "skipped", "note": "not run (no saved result)"})
            continue
        cmps = compare.comparisons(name, records or [], tolerance)
        counts = {v: sum(c["verdict"] == v for c in cmps) for v in ("reproduced", "better",
                                                                     "not reproduced")}
        recs.append({**head, **{k: v for k, v in run.items() if k not in ("record", "section")},
                     "n_comparisons": len(cmps), "n_reproduced": counts["reproduced"],
                     "n_better": counts["better"], "n_not_reproduced": counts["not reproduced"]})
        for c in cmps:
            c["command"] = run["command"]
        recs += cmps
        for v in compare.validations(name, records or []):
            v["command"] = run["command"]
            recs.append(v)
        for f in sections.figures_of(name, root):
            num = sections.figure_number(name, f)
            recs.append({"record": "figure", "section": name, "file": f"sections/{name}/{f}",
                         "dissertation_figure": num,
                         "caption": captions.figure_caption(num) if num else None,
                         "command": run["command"]})
    recs += errata_records(root, run_errata_tests)
    return recs
