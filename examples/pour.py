"""The pour task (examples/pour/) solved from Python, over several seeds, each plan validated.

    python examples/pour.py [--seeds 10] [--policy learned|random]

The task is files outside the package: examples/pour/task.py (the Task), domain.pddl and
stream.pddl. The same runs from the command line: `treetamp solve examples/pour/scene.yaml`.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import treetamp
from treetamp.tasks import get_task

HERE = Path(__file__).resolve().parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--policy", default="learned")
    args = ap.parse_args()
    task = get_task(HERE / "pour")
    ok = 0
    for seed in range(args.seeds):
        r = treetamp.solve(HERE / "pour" / "scene.yaml", policy=args.policy, seed=seed, task=task,
                           time_limit=30)
        ok += r.solved and r.validated
        steps = " -> ".join(s["name"] for s in r.plan)
        print(f"seed {seed}: {'validated' if r.validated else 'NOT validated'} in "
              f"{r.time_s['total']:.2f} s: {steps or r.stop_reason}")
    print(f"{ok}/{args.seeds} solved and validated")
    return 0 if ok == args.seeds else 1


if __name__ == "__main__":
    raise SystemExit(main())
