"""``softarm sweep SPEC.toml``: run a sweep from a spec file (see docs/sweeps.md)."""

from __future__ import annotations

import json
import sys

from softarm.cli_args import parser, positive_int


def main(argv: list[str]) -> int:
    """Entry point of ``softarm sweep``; returns the exit code (1 if any task failed)."""
    from softarm.sweep.registry import STUDIES

    ap = parser("sweep", "Run a parameter sweep or Monte-Carlo study on Dask.")
    ap.epilog = ("registered studies: " + ", ".join(f"{s.name} ({s.description})"
                                                  for s in STUDIES.values()))
    ap.add_argument("spec", help="TOML sweep specification")
    ap.add_argument("--scheduler", default=None,
                    help="Dask scheduler tcp://host:port (default: $SOFTARM_DASK_SCHEDULER, "
                         "else a LocalCluster)")
    ap.add_argument("--workers", type=positive_int, default=None,
                    help="LocalCluster worker processes (default: spec 'workers', else one per core)")
    ap.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    ap.add_argument("--output", default=None, help="override the spec's Parquet output path")
    ap.add_argument("--retry-failed", action="store_true", help="rerun tasks stored as errors")
    ap.add_argument("--no-figure", action="store_true", help="skip the study's figure")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--dry-run", action="store_true", help="print the tasks and exit")
    ap.add_argument("--json", action="store_true", help="print a summary record as JSON")
    a = ap.parse_args(argv)
    if a.workers is not None and a.workers < 1:
        ap.error(f"--workers must be >= 1, got {a.workers}")

    import dataclasses

    from softarm.sweep.runner import expand, run_sweep
    from softarm.sweep.spec import SpecError, load_spec

    try:
        spec = load_spec(a.spec)
    except (SpecError, OSError) as exc:
        print(f"softarm sweep: {exc}", file=sys.stderr)
        return 2
    if a.output:
        spec = dataclasses.replace(spec, output=a.output)
    if a.dry_run:
        for key, params, seed in expand(spec):
            print(json.dumps({"task_key": key, "seed": seed, **params}))
        return 0
    try:
        res = run_sweep(spec, scheduler=a.scheduler, workers=a.workers, serial=a.serial,
                        progress=False if a.no_progress else None, retry_failed=a.retry_failed,
                        figure=not a.no_figure)
    except ValueError as exc:
        print(f"softarm sweep: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. no scheduler at --scheduler / $SOFTARM_DASK_SCHEDULER
        print(f"softarm sweep: cannot reach the Dask scheduler: {exc}", file=sys.stderr)
        return 2
    summary = {"study": spec.study, "output": res.output, "figure": res.figure,
               "tasks": res.n_tasks, "run": res.n_run, "skipped_finished": res.n_skipped,
               "failed": res.n_failed, "workers": res.workers, "wall_time_s": res.wall_time_s}
    if a.json:
        print(json.dumps([summary], indent=1))
    else:
        print(f"{spec.study}: {res.n_tasks} tasks ({res.n_run} run, {res.n_skipped} already done, "
              f"{res.n_failed} failed) on {res.workers} worker(s) in {res.wall_time_s:.1f} s\n"
              f"  results: {res.output}" + (f"\n  figure:  {res.figure}" if res.figure else ""))
    return 1 if res.n_failed else 0
