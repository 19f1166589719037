"""toponav benchmarks: the performance suite, as a script.

    python benchmarks/run.py [--quick] [--skip-demo] [--only raycast,mcl,...] [--json OUT]

The same as ``toponav bench perf`` (the suite lives in
:mod:`toponav.eval.perf`, so that an installed toponav has it too); this
script stays for the commands that already call it. See
docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from toponav.eval.perf import BENCHMARKS, goal_summary, run_suite


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer rays, pairs and repeats (the demo is skipped)")
    ap.add_argument("--skip-demo", action="store_true", help="leave out the demo's wall time")
    ap.add_argument("--only", help=f"comma-separated subset of {','.join(BENCHMARKS)}")
    ap.add_argument("--json", type=Path, help="write results here")
    args = ap.parse_args()
    names = [n.strip() for n in args.only.split(",")] if args.only else list(BENCHMARKS)
    if args.skip_demo:
        names = [n for n in names if n != "demo"]
    doc = run_suite("quick" if args.quick else "full", names, progress=lambda s: print(f"  {s}", file=sys.stderr))
    for r in doc["results"]:
        value = "-" if r["toponav"] is None else f"{r['toponav']:.4g}"
        ratio = "" if r["speedup"] is None else f"  {r['speedup']:.2f}x {r['peer']}"
        met = {True: "  goal met", False: "  goal MISSED", None: ""}[r["meets_goal"]]
        print(f"{r['benchmark']:<90} {value:>10} {r['unit']:<10}{ratio}{met}")
    met, missed, undecided = goal_summary(doc)
    print(f"goals: {met} met, {missed} missed, {undecided} undecided")
    if args.json:
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
