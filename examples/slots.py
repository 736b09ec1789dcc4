"""Items packed into the numbered slots of a shelf: a list function picks each item's slot.

    python examples/slots.py                 # three fragile items and a box, five slots

Slot s is SLOT_WIDTHS[s] wide; `free-slots(i)` lists, leftmost first, the slots wide
enough for item i (a discrete decision of the tree). `apart` tests two items' slots: never
the same slot, and never adjacent when both items are fragile. Listed first, the narrow
fragile items both want slot 0 and then 1, which conflict, so the search backtracks over
the list decisions until the fragile items stand in 0, 2, 4 and the box in 1 or 3.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from treetamp.engine import ListFn, make_problem, solve

HERE = Path(__file__).parent
SLOT_WIDTHS = (1, 1, 3, 1, 3)
ITEMS = {"i1": (1, True), "i2": (1, True), "i3": (3, True), "box": (1, False)}  # width, fragile


def free_slots(items: dict):
    def fn(item: str):
        width = items[item][0]
        return [(s,) for s, w in enumerate(SLOT_WIDTHS) if w >= width]
    return fn


def apart_fn(items: dict):
    def apart(i: str, s: int, i2: str, s2: int) -> bool:
        if i == i2:
            return True
        if s == s2:
            return False
        return not (items[i][1] and items[i2][1] and abs(s - s2) == 1)
    return apart


def problem(seed: int = 0, items: dict | None = None, stream_map: dict | None = None):
    """The problem; `seed` only shuffles the order of the init and goal facts.

    `items` replaces ITEMS and `stream_map` entries replace the streams (for variants).
    """
    items = dict(ITEMS if items is None else items)
    names = list(items)
    np.random.default_rng(seed).shuffle(names)
    init = []
    for i in names:
        init += [("Item", i), ("Unpacked", i)]
    goal = ("and", *[("Packed", i) for i in names])
    streams = {"free-slots": ListFn(free_slots(items)), "apart": apart_fn(items)}
    streams.update(stream_map or {})
    return make_problem(HERE / "slots_domain.pddl", HERE / "slots_stream.pddl", init, goal, streams)


def check(plan, items: dict | None = None) -> list[str]:
    """What is wrong with `plan`, replayed on the shelf: [] for a valid plan."""
    items = ITEMS if items is None else items
    where: dict[str, int] = {}
    problems = []
    for name, args in plan:
        if name != "pack" or len(args) != 2:
            problems.append(f"unknown action {name}{tuple(args)}")
            continue
        i, s = args
        if i not in items or i in where:
            problems.append(f"{i} is unknown or packed twice")
            continue
        if not (isinstance(s, int) and 0 <= s < len(SLOT_WIDTHS)) or SLOT_WIDTHS[s] < items[i][0]:
            problems.append(f"{i} does not fit slot {s!r}")
        for j, t in where.items():
            if t == s:
                problems.append(f"{i} and {j} share slot {s}")
            elif items[i][1] and items[j][1] and abs(s - t) == 1:
                problems.append(f"fragile {i} and {j} in adjacent slots {s}, {t}")
        where[i] = s
    problems += [f"{i} is not packed" for i in items if i not in where]
    return problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=30.0)
    args = ap.parse_args(argv)
    sol = solve(problem(args.seed), seed=args.seed, time_limit=args.time_limit)
    if not sol.solved:
        print(f"no plan ({sol.stop_reason}); failures by stream: {sol.failures}")
        return 1
    for k, (name, a) in enumerate(sol.plan, 1):
        fragile = "fragile" if ITEMS[a[0]][1] else "sturdy"
        print(f"{k:2d}. {name} {a[0]} ({fragile}, width {ITEMS[a[0]][0]}) -> slot {a[1]}")
    print(f"cost {sol.cost:.0f} | {sol.stats['time_s']:.3f} s | skeletons opened "
          f"{sol.stats['skeletons_opened']} | stream calls {sol.stats['calls']} | "
          f"failures {sol.failures}")
    problems = check(sol.plan)
    print("check:", "ok" if not problems else "; ".join(problems))
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
