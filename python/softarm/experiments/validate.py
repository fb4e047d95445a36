"""``softarm validate``: the rod solver against known answers, as a table or JSON."""

from __future__ import annotations

import json
import sys

from softarm import validation
from softarm.cli_args import parser


def main(argv: list[str]) -> int:
    ap = parser("validate", __doc__)
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    ap.add_argument("--quick", action="store_true", help="skip the dynamic frequency case")
    args = ap.parse_args(argv)
    rows = validation.all_cases(quick=args.quick)
    if args.json:
        print(json.dumps([{k: (bool(v) if k == "pass" else v) for k, v in r.items()} for r in rows],
                         indent=1, default=float))
    else:
        w = max(len(r["case"]) for r in rows)
        print(f"{'case':<{w}}  {'expected':>13}  {'computed':>13}  {'rel_error':>9}  pass")
        for r in rows:
            print(f"{r['case']:<{w}}  {r['expected']:13.6g}  {r['computed']:13.6g}  "
                  f"{r['rel_error']:9.2e}  {'yes' if r['pass'] else 'NO'}")
    failed = [r["case"] for r in rows if not r["pass"]]
    if failed:
        print(f"{len(failed)} case(s) failed: {', '.join(failed)}", file=sys.stderr)
        for name in failed:
            if name in validation.KNOWN_FAILURES:
                print(f"  known failure {name}: {validation.KNOWN_FAILURES[name]}",
                      file=sys.stderr)
    return 1 if failed else 0
