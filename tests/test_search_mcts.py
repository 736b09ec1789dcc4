"""The whole loop on synthetic problems: solve, give up early, open skeletons, budgets, seeds."""
from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from treetamp.search import Decision, RandomPolicy, SearchConfig, search, tree_to_dict
from treetamp.skeleton.types import ActionStep, is_placeholder

from .test_search_support import (DIRECTIONS, FakeClock, TableRunner, chain_skeleton, fail,
                                  pick_runner, pick_skeleton)

CONT = Decision("continuous", dim=2)


def test_one_direction_of_five_works_and_the_plan_binds_everything():
    for seed in range(8):
        sk = pick_skeleton()
        res = search([sk], pick_runner(), RandomPolicy(), np.random.default_rng(seed))
        assert res.solved and res.stop_reason == "solved"
        assert res.skeleton is sk
        assert set(res.bindings) == set(sk.placeholders())
        assert res.bindings["#d0"] == "+X"
        assert res.bindings["#q1"][0] < 0.5
        assert [a.action for a, _ in res.plan] == ["move_base", "pick"]
        for action, args in res.plan:
            assert isinstance(action, ActionStep) and len(args) == len(action.args)
            for name, value in zip(action.args, args):
                if is_placeholder(name):
                    assert value == res.bindings[name]
                else:
                    assert value == name                  # real objects keep their names
        assert res.value > 1.0
        assert res.failures[("sample-grasp", "blocked")] <= 4 * 3


def test_unsolvable_problem_ends_early_with_failures_counted():
    clock = FakeClock()
    runner = pick_runner(base_ok=False, clock=clock, run_cost_s=0.01)
    res = search([pick_skeleton()], runner, RandomPolicy(), np.random.default_rng(5),
                 config=SearchConfig(max_continuous_children=10, cap_doublings=0), time_limit=1e6,
                 clock=clock)
    assert not res.solved and res.plan == [] and res.bindings == {}
    assert res.stop_reason == "exhausted"
    assert res.time_s < 10.0                       # far from the budget
    # 4 blocked directions x 3 grasp tries; +X: 3 grasp tries x 10 base seeds
    assert res.failures == Counter({("sample-grasp", "blocked"): 12,
                                    ("sample-base-position", "no-base-pose"): 30})
    assert res.iterations == 42                    # one terminal per iteration
    assert not res.root.alive
    rec = res.failure_records
    assert {(f.step, f.reason) for f in rec} == set(res.failures)
    assert all(f.inputs and f.inputs[0] == "box1" for f in rec)


def test_deterministic_transitions_are_not_retried():
    runner = pick_runner(base_ok=False, deterministic=frozenset({"sample-grasp"}))
    res = search([pick_skeleton()], runner, RandomPolicy(), np.random.default_rng(5),
                 config=SearchConfig(max_continuous_children=10, cap_doublings=0))
    assert res.stop_reason == "exhausted"
    assert res.failures == Counter({("sample-grasp", "blocked"): 4,
                                    ("sample-base-position", "no-base-pose"): 10})


def test_no_skeletons_at_all_is_answered_at_once():
    res = search([], pick_runner(), RandomPolicy(), np.random.default_rng(0))
    assert not res.solved and res.stop_reason == "exhausted" and res.iterations == 0


def test_root_opens_skeletons_at_the_right_root_visit_counts():
    # Branches that never succeed and never close: only the 6 n^2 rule opens skeletons.
    runner = TableRunner({"c1": CONT, "c2": CONT}, {"c2": lambda *a: fail("nope")})
    cfg0 = SearchConfig(max_continuous_children=None)
    sks = [chain_skeleton(("c1", "c2"), index=i) for i in range(4)]

    def opened_after(n: int) -> int:
        cfg = SearchConfig(**{**cfg0.__dict__, "max_iterations": n})
        return search(iter(sks), runner, RandomPolicy(), np.random.default_rng(0),
                      cfg).skeletons_opened

    assert [opened_after(n) for n in (1, 6, 7, 24, 25, 54, 55)] == [1, 1, 2, 2, 3, 3, 4]


def test_root_opens_the_next_skeleton_at_once_when_all_branches_are_dead():
    dead = chain_skeleton(("t-dead",), index=0)
    runner = pick_runner()
    runner.rules["t-dead"] = lambda *a: fail("always")
    sks = iter([dead, pick_skeleton(index=1)])
    res = search(sks, runner, RandomPolicy(), np.random.default_rng(2))
    assert res.solved and res.skeleton.index == 1
    first = res.root.children[0]
    assert not first.alive and first.visits == 3           # three tries, then the next one
    assert res.failures[("t-dead", "always")] == 3


def test_skeletons_are_pulled_lazily():
    pulled = []

    def gen():
        for i in range(100):
            pulled.append(i)
            yield pick_skeleton(index=i)

    res = search(gen(), pick_runner(ik_fail_p=0.0), RandomPolicy(), np.random.default_rng(0))
    assert res.solved and len(pulled) == res.skeletons_opened <= 2


def test_time_budget_is_respected_with_a_fake_clock():
    clock = FakeClock()
    # Never solvable, never closes: only the budget stops it. Each run() costs 0.5 s.
    runner = TableRunner({"c1": CONT, "c2": CONT}, {"c2": lambda *a: fail("nope")},
                         clock=clock, run_cost_s=0.5)
    cfg = SearchConfig(max_continuous_children=None)
    res = search([chain_skeleton(("c1", "c2"))], runner, RandomPolicy(),
                 np.random.default_rng(0), cfg, time_limit=30.0, clock=clock)
    assert res.stop_reason == "time" and not res.solved
    assert res.time_s >= 30.0
    assert res.time_s < 30.0 + 2 * 0.5          # stopped at the first boundary after the limit
    assert res.time_s == pytest.approx(0.5 * len(runner.calls))   # the injected clock only
    assert res.iterations > 10


def test_time_limit_zero_runs_nothing_and_ticking_clock_counts():
    clock = FakeClock(tick=1.0)
    res = search([pick_skeleton()], pick_runner(base_ok=False), RandomPolicy(),
                 np.random.default_rng(0), time_limit=5.0, clock=clock)
    assert res.stop_reason == "time" and 1 <= res.iterations <= 5
    res0 = search([pick_skeleton()], pick_runner(), RandomPolicy(), np.random.default_rng(0),
                  time_limit=0.0, clock=FakeClock())
    assert res0.iterations == 0 and not res0.solved


def _tree(seed: int, **cfg) -> dict:
    res = search([pick_skeleton(), pick_skeleton(index=1)], pick_runner(ik_fail_p=0.6),
                 RandomPolicy(), np.random.default_rng(seed),
                 SearchConfig(stop_at_first_plan=False, max_iterations=150, **cfg),
                 time_limit=1e9, clock=FakeClock())
    return tree_to_dict(res)


def test_same_seed_same_tree_and_another_seed_another():
    a, b, c = _tree(11), _tree(11), _tree(12)
    assert a == b
    assert a["nodes"] != c["nodes"]
    json.dumps(a)                                  # JSON-serialisable as it stands


def test_keep_searching_returns_the_highest_value_plan():
    d = _tree(4)
    successes = [n for n in d["nodes"] if n["success"]]
    assert len(successes) >= 2
    chosen = [n for n in successes if n["on_plan"]]
    assert len(chosen) == 1
    assert chosen[0]["value"] == max(n["value"] for n in successes)
    assert d["summary"]["value"] == pytest.approx(chosen[0]["value"])


def test_export_has_every_field_and_the_plan_path():
    res = search([pick_skeleton()], pick_runner(), RandomPolicy(), np.random.default_rng(0))
    d = tree_to_dict(res)
    nodes = {n["id"]: n for n in d["nodes"]}
    assert len(nodes) == res.nodes
    keys = {"id", "parent", "depth", "kind", "step", "decision", "visits", "value", "alive",
            "failure", "on_plan"}
    assert all(keys <= set(n) for n in nodes.values())
    assert nodes[0]["kind"] == "root" and nodes[0]["parent"] is None
    kinds = {n["kind"] for n in nodes.values()}
    assert kinds == {"root", "skeleton", "decision", "transition", "terminal"}
    # the plan path runs root -> skeleton -> ... -> success, parent links intact
    path = [n for n in nodes.values() if n["on_plan"]]
    leaf = next(n for n in path if n["success"])
    walk = [leaf]
    while walk[-1]["parent"] is not None:
        walk.append(nodes[walk[-1]["parent"]])
    assert {n["id"] for n in walk} == {n["id"] for n in path}
    assert any(n["decision"] == "+X" for n in path)
    failed = [n for n in nodes.values() if n["failure"]]
    assert all(not n["alive"] and n["kind"] == "terminal" for n in failed)
    assert all(set(n["failure"]) == {"step", "reason", "inputs", "detail"} for n in failed)
    base = next(n for n in path if n["step"] and n["step"].startswith("sample-base-position"))
    assert base["kind"] == "decision"
    json.dumps(d)


def test_tree_to_dict_accepts_a_root_node():
    res = search([pick_skeleton()], pick_runner(), RandomPolicy(), np.random.default_rng(0))
    d = tree_to_dict(res.root)
    assert "summary" not in d and len(d["nodes"]) == res.nodes


def test_terminal_values_follow_equation_2():
    res = search([pick_skeleton()], pick_runner(), RandomPolicy(), np.random.default_rng(6))
    total = 4                                      # D, T, D, T
    for n in res.root.walk():
        if n.is_terminal:
            expect = 0.1 * (n.level / total + 1 / max(n.motion_cost, 1.0)) + (1.0 if n.success else 0)
            assert n.value == pytest.approx(expect)


def test_random_policy():
    pol = RandomPolicy()
    rng = np.random.default_rng(0)
    d = Decision("discrete", DIRECTIONS)
    step = pick_skeleton().operators[0]
    seen = {pol.propose(step, d, {}, ["+Z", "+X"], rng) for _ in range(200)}
    assert seen == {"-X", "+Y", "-Y"}
    assert pol.propose(step, d, {}, list(DIRECTIONS), rng) is None
    seed = pol.propose(step, CONT, {}, [], rng)
    assert seed.shape == (2,) and np.all((seed >= 0) & (seed < 1))
    assert pol.name == "random"


def test_a_policy_bug_is_loud():
    class Repeats:
        name = "repeats"

        def propose(self, step, decision, bindings, tried, rng):
            return decision.choices[0]

    with pytest.raises(ValueError, match="again"):
        search([pick_skeleton()], pick_runner(good_direction=None), Repeats(),
               np.random.default_rng(0))


def test_a_policy_that_declines_closes_the_node():
    class TwoSeeds:
        name = "two-seeds"

        def propose(self, step, decision, bindings, tried, rng):
            if decision.kind == "discrete":
                return RandomPolicy().propose(step, decision, bindings, tried, rng)
            return None if len(tried) >= 2 else np.array([0.9, 0.5])   # both seeds collide

    res = search([pick_skeleton()], pick_runner(), TwoSeeds(), np.random.default_rng(0))
    assert not res.solved and res.stop_reason == "exhausted"
    assert res.failures[("sample-base-position", "base-collision")] == 3 * 2
    assert res.policy == "two-seeds"


def test_a_raising_runner_is_recorded_not_fatal():
    runner = pick_runner()

    def boom(*a):
        raise RuntimeError("stream crashed")

    runner.rules["sample-grasp"] = boom
    res = search([pick_skeleton()], runner, RandomPolicy(), np.random.default_rng(0))
    assert not res.solved and res.stop_reason == "exhausted"
    assert res.failures[("sample-grasp", "exception")] == 15
    assert "stream crashed" in res.failure_records[0].detail


def test_failures_without_inputs_get_them_filled_in():
    from treetamp.search.interfaces import Failure, Outcome

    runner = pick_runner()
    base_run = runner.run

    def run(step, bindings, choice, state, rng):
        if step.name == "sample-grasp":
            return Outcome(ok=False, failure=Failure("", "blocked"))
        return base_run(step, bindings, choice, state, rng)

    runner.run = run
    res = search([pick_skeleton()], runner, RandomPolicy(), np.random.default_rng(0))
    assert res.failures[("sample-grasp", "blocked")] == 15
    assert all(f.inputs[0] == "box1" and f.inputs[1].startswith("#d0=")
               for f in res.failure_records)


class Pruning:
    """Believes only +Z and -Y can work: proposes those, declines the rest."""

    name = "pruning"

    def __init__(self, with_fallback: bool):
        self.fallbacks: list = []
        if with_fallback:
            self.fallback = self._fallback

    def propose(self, step, decision, bindings, tried, rng):
        if decision.kind == "continuous":
            return np.array([0.2, 0.5, 0.5])
        wanted = [d for d in ("+Z", "-Y") if d not in tried]
        return wanted[0] if wanted else None

    def _fallback(self, step, decision, bindings, tried, rng):
        choice = next(d for d in ("+Y", "-X", "+X") if d not in tried)
        self.fallbacks.append(choice)
        return choice


@pytest.mark.parametrize("with_fallback", [True, False])
def test_pruned_directions_are_deferred_not_lost(with_fallback):
    policy = Pruning(with_fallback)
    res = search([pick_skeleton()], pick_runner(good_direction="+X", ik_fail_p=0.0), policy,
                 np.random.default_rng(0))
    assert res.solved
    direction_node = next(n for n in res.root.walk() if n.kind == "decision" and n.level == 0)
    order = direction_node.tried()
    assert order[:2] == ["+Z", "-Y"]          # the policy's choices first, while they lived
    if with_fallback:
        assert order[2:] == ["+Y", "-X", "+X"] and policy.fallbacks == order[2:]
    else:                                       # decision order among the pruned ones
        assert order[2:] == ["+X"]


class LateGoodSeed:
    """+X first; base seeds that collide for the first 10 tries, then a free one."""

    name = "late"

    def propose(self, step, decision, bindings, tried, rng):
        if decision.kind == "discrete":
            return next(d for d in ("+X", "+Z", "-X", "+Y", "-Y") if d not in tried)
        return np.array([0.9 if len(tried) < 10 else 0.1, 0.5, 0.5])


@pytest.mark.parametrize("doublings, solved", [(0, False), (1, True)])
def test_a_capped_decision_is_reopened_with_a_doubled_cap(doublings, solved):
    cfg = SearchConfig(max_continuous_children=10, cap_doublings=doublings)
    res = search([pick_skeleton()], pick_runner(good_direction="+X", ik_fail_p=0.0), LateGoodSeed(),
                 np.random.default_rng(0), config=cfg)
    assert res.solved is solved
    assert res.stop_reason == ("solved" if solved else "exhausted")
    # three grasp retries (the runner is not deterministic), each with 10 colliding seeds
    assert res.failures[("sample-base-position", "base-collision")] == 30
