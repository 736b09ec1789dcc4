"""Many generated scenes through one Session: no solve may raise, whatever the load.

    python benchmarks/bench_session_stress.py --per-family 250 --time-limit 5 [--json out.json]

Issue 21's check: 1,500 scenes (open, blocked, cluttered, unreachable, place, rearrange,
250 each by default) solved one after another in one Session, on a machine kept busy by
other processes. Prints the exceptions (there should be none), the answers by stop reason,
and how many ended on the budget; --json keeps every answer (scene, solved, stop reason,
plan) so two runs (an idle and a loaded machine) can be compared with --compare.
"""
from __future__ import annotations

import argparse
import collections
import json
import time
import traceback


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", nargs="*",
                    default=["open", "blocked", "cluttered", "unreachable", "place", "rearrange"])
    ap.add_argument("--per-family", type=int, default=250)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--policy", default="learned")
    ap.add_argument("--json", help="write every answer here")
    ap.add_argument("--compare", help="a --json file of another run: count differing answers")
    args = ap.parse_args()

    import treetamp
    from treetamp.world.generate import generate_scenes

    specs = [s for fam in args.families for s in generate_scenes(fam, args.per_family, args.seed)]
    answers, errors, stops = [], [], collections.Counter()
    t0 = time.perf_counter()
    with treetamp.Session() as session:
        for i, spec in enumerate(specs):
            try:
                r = session.solve(spec, policy=args.policy, seed=i, time_limit=args.time_limit)
            except Exception as exc:  # noqa: BLE001 - what this script counts
                errors.append((spec.name, f"{type(exc).__name__}: {exc}", traceback.format_exc()))
                continue
            stops[r.stop_reason] += 1
            over = r.time_s["total"] - args.time_limit
            answers.append({"scene": spec.name, "solved": r.solved, "validated": r.validated,
                            "stop": r.stop_reason, "plan": r.plan, "over_s": round(over, 3)})
            if (i + 1) % 100 == 0:
                print(f"  {i + 1}/{len(specs)} ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"{len(specs)} scenes, {len(errors)} exceptions, {time.perf_counter() - t0:.0f} s")
    for name, msg, _ in errors[:10]:
        print(f"  {name}: {msg}")
    print("stop reasons:", dict(stops))
    print("largest overrun of the limit: "
          f"{max((a['over_s'] for a in answers), default=0):.3f} s")
    print(f"solved {sum(a['solved'] for a in answers)}, validated {sum(a['validated'] for a in answers)}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"answers": answers, "errors": [e[:2] for e in errors]}, f)
    if args.compare:
        other = {a["scene"]: a for a in json.load(open(args.compare))["answers"]}
        differ = [a["scene"] for a in answers if a["scene"] in other
                  and (a["solved"], a["plan"]) != (other[a["scene"]]["solved"], other[a["scene"]]["plan"])
                  and "time" not in (a["stop"], other[a["scene"]]["stop"])]
        print(f"answers differing from {args.compare} (budget stops excepted): {len(differ)}", differ[:10])


if __name__ == "__main__":
    main()
