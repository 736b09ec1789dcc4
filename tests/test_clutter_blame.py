"""Clutter (issue 22): targets each closed on every side but one by two blockers.

Hand-made problems: the probe that blames a later target's blockers up front, the "one
per target" targeted question, tiers asked early, the skeleton score per target.
"""
from __future__ import annotations

from collections import Counter
from types import SimpleNamespace

import numpy as np
import pytest

from treetamp.engine.skeletons import SkeletonSource
from treetamp.engine.tiers import Tiers
from treetamp.engine.targeted import question
from treetamp.lang.pddl import parse_domain, parse_problem
from treetamp.search.blame import Blame, Obstruction
from treetamp.search.config import SearchConfig
from treetamp.search.interfaces import Decision, Failure, Outcome
from treetamp.search.mcts import _score, search
from treetamp.search.policies import RandomPolicy
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

# target -> {side: the blocker that closes it}
SIDES = {"a": {"x": "c1", "y": "c2"}, "b": {"x": "c3", "y": "c4"}}


class _HandRunner:
    """dir(o) picks a side, grasp(o #d) fails naming the blocker of that side while it stands
    (deterministic, reads only where things stand), pick(o ...) moves o."""

    def __init__(self) -> None:
        self.grasps: list[tuple] = []

    def root_state(self):
        return frozenset(("atpose", o, f"p-{o}") for o in ("a", "b", "c1", "c2", "c3", "c4"))

    def standing(self, state):
        return state & self.root_state()

    def decision(self, step):
        if isinstance(step, StreamStep) and step.stream == "dir":
            return Decision("discrete", choices=("x", "y"))
        return None

    def run(self, step, bindings, choice, state, rng):
        if isinstance(step, ActionStep):
            o = step.args[0]
            return Outcome(True, state=frozenset(f for f in state if f[1] != o), deterministic=True)
        if step.stream == "dir":
            return Outcome(True, {step.outputs[0]: choice}, deterministic=True)
        o, side = step.inputs[0], bindings[step.inputs[1]]
        self.grasps.append((o, side, state == self.root_state()))
        blocker = SIDES[o][side]
        if ("atpose", blocker, f"p-{blocker}") in state:
            return Outcome(False, deterministic=True, failure=Failure(
                "grasp", "grasp-infeasible", (o, side), culprits=(blocker, f"p-{blocker}")))
        return Outcome(True, {step.outputs[0]: (o, side)}, deterministic=True)


def _targets_only() -> Skeleton:
    ops = []
    for i, o in enumerate(("a", "b")):
        ops += [StreamStep("dir", (o,), (f"#d{i}",)), StreamStep("grasp", (o, f"#d{i}"), (f"#g{i}",)),
                ActionStep("pick", (o, f"p-{o}", f"#g{i}"))]
    return Skeleton(tuple(op for op in ops if isinstance(op, ActionStep)), tuple(ops))


def test_one_failure_probes_every_target_and_blames_the_later_ones_blockers():
    """Before: one descent failed at a's grasp and blamed nothing yet (one side tried), and b,
    behind a in every skeleton, was never reached: its blockers c3, c4 were never blamed (clutter
    of 9: box6's blockers). Now the failure names c1, so every target's grasp is probed at the root
    state on both sides: a's and b's blockers are all confirmed after one iteration."""
    runner = _HandRunner()
    res = search([_targets_only()], runner, RandomPolicy(), np.random.default_rng(0),
                 SearchConfig(max_iterations=1), time_limit=5.0)
    got = {(o.fact[1], o.before[0], o.before[1][0][1]) for o in res.blame.obstructions}
    assert got == {("c1", "pick", "a"), ("c2", "pick", "a"), ("c3", "pick", "b"), ("c4", "pick", "b")}
    assert sum(1 for g in runner.grasps if g[2]) == 1 + 4       # the tree's grasp and four probes


def test_a_probe_with_a_free_side_blames_nothing():
    SIDES["b"]["y"] = "nobody"
    try:
        res = search([_targets_only()], _HandRunner(), RandomPolicy(), np.random.default_rng(0),
                     SearchConfig(max_iterations=1), time_limit=5.0)
    finally:
        SIDES["b"]["y"] = "c4"
    assert {o.fact[1] for o in res.blame.obstructions} == {"c1", "c2"}


# ---------------------------------------------------------------- the question
DOMAIN = """
(define (domain boxes)
  (:requirements :strips :negative-preconditions :action-costs)
  (:predicates (AtPose ?b ?p) (Holding ?b) (HandEmpty) (Away ?b))
  (:action pick :parameters (?b ?p)
    :precondition (and (AtPose ?b ?p) (HandEmpty))
    :effect (and (Holding ?b) (not (AtPose ?b ?p)) (not (HandEmpty)) (increase (total-cost) 1)))
  (:action drop :parameters (?b)
    :precondition (Holding ?b)
    :effect (and (Away ?b) (HandEmpty) (not (Holding ?b)) (increase (total-cost) 1))))
"""
PROBLEM = """
(define (problem p) (:domain boxes)
  (:objects a b c1 c2 c3 c4 p-a p-b p-c1 p-c2 p-c3 p-c4)
  (:init (HandEmpty) (AtPose a p-a) (AtPose b p-b) (AtPose c1 p-c1) (AtPose c2 p-c2)
         (AtPose c3 p-c3) (AtPose c4 p-c4))
  (:goal (and (Away a) (Away b))))
"""


def _obstructions():
    out = []
    for target, blockers in (("a", ("c1", "c2")), ("b", ("c3", "c4"))):
        before = ("pick", ((0, target), (1, f"p-{target}")), ())
        out += [Obstruction(("atpose", c, f"p-{c}"), before, "grasp", (target,)) for c in blockers]
    return out


def test_the_split_grows_with_the_targets_not_as_their_power():
    """Before: the copies split for one target were split again for the next, so the picks
    multiplied per target (clutter of 18, 6 targets: Fast Downward's translator ran past 90 s);
    a copy bound to another target never applies to this one."""
    dom = parse_domain(DOMAIN)
    pddl = parse_problem(PROBLEM, dom)
    q = question(dom, None, pddl, _obstructions())
    picks = [a.name for a in q.domain.actions if a.name.startswith("pick")]
    assert len(picks) == 1 + 2              # off both subjects, then one copy per target
    q = question(dom, None, pddl, _obstructions(), any_of=True)
    picks = [a.name for a in q.domain.actions if a.name.startswith("pick")]
    assert len(picks) == 1 + 2 * 2          # one copy per blocker: "the first one moved"


def test_one_blocker_per_target_is_the_first_question_then_all_at_once():
    fluents = frozenset(o.fact for o in _obstructions()) | {("atpose", "a", "p-a"), ("atpose", "b", "p-b")}
    src = SkeletonSource(SimpleNamespace(domain=None, streams=None), SimpleNamespace(goal=None), (),
                         fluents, 5, 40, 8, 10.0)
    asked = []
    src._undo = lambda obs, any_of=False: asked.append((len(tuple(obs)), any_of)) or [object()]
    blame = Blame()
    for o in _obstructions():
        blame.obstructions[o] = 1
    # One of each first, then all four in the same call (a pocket needs both boxes gone:
    # waiting for the next call cost rearrange-0-000 40 s); no single per blocker.
    assert len(src.targeted(blame)) == 2
    assert asked == [(4, True), (4, False)]
    src.targeted(blame)
    assert asked == [(4, True), (4, False)]   # nothing asked twice


def test_a_skeleton_that_frees_each_target_once_scores_as_one_that_moves_every_blocker():
    blame = Blame()
    for o in _obstructions():
        blame.obstructions[o] = 1
        for a in o.fact[1:]:
            blame[a] += 1

    def sk(*boxes):
        acts = tuple(ActionStep("pick", (b, f"p-{b}")) for b in boxes)
        return Skeleton(acts, acts)
    one_each, every, half = sk("c1", "c3", "a", "b"), sk("c1", "c2", "c3", "c4", "a", "b"), sk("c1", "a", "b")
    assert _score(one_each, blame) == _score(every, blame) > _score(half, blame)


# ---------------------------------------------------------------- tiers
class _Source:
    def __init__(self, name, n, targeted=0):
        self.items = [f"{name}{i}" for i in range(n)]
        self.extra = [f"{name}-t{i}" for i in range(targeted)]
        self._seen, self._actions, self.reports = set(), set(), []
        self.planner_calls, self.deadline, self.seen, self.budget_ended = 0, float("inf"), n, False

    def __next__(self):
        if not self.items:
            raise StopIteration
        return self.items.pop(0)

    def ready(self):
        return len(self.items)

    def targeted(self, blame):
        out, self.extra = self.extra, []
        return out


def test_a_confirmed_obstruction_asks_the_last_tier_at_once():
    """Before: the last tier was asked only once the small one ran dry (clutter of 18: 720
    orderings of the targets, 160 planned and opened before a blocker could move)."""
    small, built = _Source("pick", 3), []
    tiers = Tiers([small, lambda: built.append(1) or _Source("move", 2, targeted=1)])
    assert next(tiers) == "pick0"
    assert tiers.targeted(Counter({"c1": 1})) == []            # objects alone: it waits
    blame = Blame()
    blame.obstructions[_obstructions()[0]] = 1                 # one target blocked: it waits
    blame.update({"c1": 1, "p-c1": 1})
    assert tiers.targeted(blame) == [] and built == []         # (rearrange's pocket: as before)
    blame.obstructions[_obstructions()[2]] = 1                 # a second target blocked
    assert tiers.targeted(blame) == ["move-t0"] and built == [1]
    assert list(tiers) == ["pick1", "pick2", "move0", "move1"]    # nothing lost, in order
