"""Lost and found in simulation: a global start, then one kidnapping, in each bundled world.

    python benchmarks/lost_and_found.py [--worlds office-loop,...] [--method metric] [--seeds 10]
                                        [--workers 2] [--json OUT]

For every world and seed the robot starts with no pose (``start: {known: false}``) at the
world's first place, heads for its tasks, and 30 s into the first task is carried to another
place (``faults.kidnap``), unseen by its odometry. Reported per world: the share of trials
whose navigator found itself within 20 s of the global start and of the kidnapping (error
within 0.5 m from then on), the median times, how often it said it was lost within 5 s of the
kidnapping, the tasks reached and the collisions while lost.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import yaml

from toponav.eval.runner import RELOCALIZED_WITHIN_M, run_scenario
from toponav.eval.scenario import load_scenario
from toponav.localization.log_relocalize import found_index
from toponav.sim.worlds import world_path

WORLDS = ("office-loop", "office-comb", "office-open")


def scenario_file(world: str, method: str, seeds: int, out: Path) -> Path:
    d = world_path(world)
    doc = yaml.safe_load((d / "scenario.yaml").read_text())
    for key in ("world", "prior"):
        if doc[key].get("map"):
            doc[key]["map"] = str((d / doc[key]["map"]).resolve())
        if doc[key].get("topomap"):
            doc[key]["topomap"] = str((d / doc[key]["topomap"]).resolve())
    places = list(doc["places"])
    start = doc["start"]["place"] if "place" in doc["start"] else places[0]
    target = next(p for p in doc["tasks"][1:] + places if p != start and p != doc["tasks"][0])
    doc["start"] = {"place": start, "theta": float(doc["start"].get("theta", 0.0)), "known": False}
    doc["faults"] = {"kidnap": {"at_s": 30.0, "to": target}}
    doc["method"] = method
    doc["trials"] = seeds
    doc.pop("seeds", None)
    p = out / f"{world}.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default=",".join(WORLDS))
    ap.add_argument("--method", default="metric")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for world in args.worlds.split(","):
            sc = load_scenario(scenario_file(world, args.method, args.seeds, Path(tmp)))
            res = run_scenario(sc, workers=args.workers)
            kid = [t.kidnap for t in res.trials if t.kidnap is not None]
            # The global start is judged up to the kidnapping (the first 30 s).
            starts = []
            for t in res.trials:
                pre = np.arange(len(t.truth)) * sc.dt < sc.kidnap[0]
                err = np.hypot(*(t.estimate[pre, :2] - t.truth[pre, :2]).T)
                k = found_index(err, RELOCALIZED_WITHIN_M)
                starts.append(None if k is None else (k + 1) * sc.dt)
            reloc = [k["relocalized_after_s"] for k in kid]
            recs = res.records
            rows.append(
                {
                    "world": world,
                    "method": args.method,
                    "trials": len(res.trials),
                    "global_found_20s_rate": float(np.mean([s is not None and s <= 20.0 for s in starts])),
                    "median_global_found_s": float(np.median([s for s in starts if s is not None]))
                    if any(s is not None for s in starts)
                    else None,
                    "kidnaps": len(kid),
                    "kidnap_noticed_5s_rate": float(
                        np.mean([k["noticed_after_s"] is not None and k["noticed_after_s"] <= 5.0 for k in kid])
                    )
                    if kid
                    else None,
                    "kidnap_found_20s_rate": float(np.mean([r is not None and r <= 20.0 for r in reloc]))
                    if kid
                    else None,
                    "median_kidnap_found_s": float(np.median([r for r in reloc if r is not None]))
                    if any(r is not None for r in reloc)
                    else None,
                    "collisions_while_lost": int(sum(k.get("collisions_while_lost", 0) for k in kid)),
                    "task_success_rate": float(np.mean([r["success"] for r in recs])),
                    "collisions": int(sum(r["collisions"] for r in recs)),
                }
            )
            r = rows[-1]
            print(
                f"{world:12s} {args.method}: global start found <= 20 s {r['global_found_20s_rate']:.0%}"
                f" (median {r['median_global_found_s']} s); kidnap noticed <= 5 s {r['kidnap_noticed_5s_rate']:.0%},"
                f" found <= 20 s {r['kidnap_found_20s_rate']:.0%} (median {r['median_kidnap_found_s']} s);"
                f" tasks {r['task_success_rate']:.0%}; collisions {r['collisions']}"
                f" ({r['collisions_while_lost']} while lost)",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps({"results": rows}, indent=2))


if __name__ == "__main__":
    main()
