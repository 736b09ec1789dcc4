"""examples/slots.py: a list-function decision the search must backtrack over."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from treetamp.engine import ListFn, make_problem, solve

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "slots.py"


def _load():
    spec = importlib.util.spec_from_file_location("slots_example", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


slots = _load()


class FirstPolicy:
    """Always the first untried choice: the list order, as a depth-first search takes it."""

    name = "first"

    def propose(self, step, decision, bindings, tried, rng):
        if decision.kind == "discrete":
            return next((c for c in decision.choices if c not in tried), None)
        return rng.random(decision.dim)


@pytest.mark.parametrize("seed", [0, 1])
def test_solves_and_backtracks(seed):
    sol = solve(slots.problem(seed), seed=seed, time_limit=20)
    assert sol.solved, (sol.stop_reason, sol.failures)
    assert slots.check(sol.plan) == []
    assert sol.failures.get("apart", {}).get("false", 0) >= 1     # some slot choice was refused
    assert sol.cost == len(slots.ITEMS)
    again = solve(slots.problem(seed), seed=seed, time_limit=20)
    assert [tuple(a) for a in again.plan] == [tuple(a) for a in sol.plan]


def test_first_listed_choices_fail():
    """Taken in list order, the two narrow fragile items both try slot 0, then 1: refused."""
    sol = solve(slots.problem(0), policy=FirstPolicy(), seed=0, time_limit=20)
    assert sol.solved and slots.check(sol.plan) == []
    assert sol.failures["apart"]["false"] >= 2
    fragile = sorted(s for _, (i, s) in sol.plan if slots.ITEMS[i][1])
    assert fragile == [0, 2, 4]


def test_check_catches_bad_plans():
    ok = [("pack", ("i1", 0)), ("pack", ("i2", 2)), ("pack", ("i3", 4)), ("pack", ("box", 1))]
    assert slots.check(ok) == []
    assert any("adjacent" in p for p in slots.check([("pack", ("i1", 0)), ("pack", ("i2", 1))]))
    assert any("share" in p for p in slots.check([("pack", ("i1", 0)), ("pack", ("box", 0))]))
    assert any("fit" in p for p in slots.check([("pack", ("i3", 0))]))
    assert any("not packed" in p for p in slots.check(ok[:3]))


def test_main():
    assert slots.main([]) == 0
    assert slots.main(["--seed", "1", "--time-limit", "20"]) == 0


def test_empty_list_fails_the_branch_without_a_crash():
    """No slot is wide enough for 'big': its branch fails, the goal's other branch is solved."""
    items = {"big": (9, True), "i1": (1, True), "i2": (1, True)}
    init = [f for i in items for f in (("Item", i), ("Unpacked", i))]
    goal = ("or", ("Packed", "big"), ("and", ("Packed", "i1"), ("Packed", "i2")))
    streams = {"free-slots": ListFn(slots.free_slots(items)), "apart": slots.apart_fn(items)}
    p = make_problem(slots.HERE / "slots_domain.pddl", slots.HERE / "slots_stream.pddl", init, goal, streams)
    sol = solve(p, seed=0, time_limit=20)
    assert sol.solved, (sol.stop_reason, sol.failures)
    assert sol.failures["free-slots"]["empty"] >= 1       # the cheaper 'big' branch was tried
    assert slots.check(sol.plan, {i: items[i] for i in ("i1", "i2")}) == []


def test_empty_list_everywhere_is_no_plan():
    sol = solve(slots.problem(0, stream_map={"free-slots": ListFn(lambda item: [])}), seed=0, time_limit=5)
    assert not sol.solved and sol.plan is None
    assert set(sol.failures) == {"free-slots"} and sol.failures["free-slots"]["empty"] >= 1
