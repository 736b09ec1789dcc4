"""A round's skeletons are built as the search asks for them, in the order the eager build
gave (engine/skeletons.py `_pull`, skeleton/generate.py `_ask_space` as a generator)."""
from __future__ import annotations

import numpy as np

from treetamp.engine import Generator, make_problem
from treetamp.engine.skeletons import SkeletonSource
from treetamp.skeleton import plans
from treetamp.skeleton.generate import generate_skeletons
from tests.test_search_stuck import DOMAIN, STREAMS       # pick any of several blocks

BLOCKS = ("a", "b", "c", "d")


def _any_block():
    def grasp(b):
        yield (np.array([0.0]),)

    def ik(b, p, g):
        yield (np.array([1.0]),)

    init = [("HandEmpty",)]
    for b in BLOCKS:
        init += [("Block", b), ("Pose", b, "p" + b), ("AtPose", b, "p" + b)]
    goal = ("or",) + tuple(("Holding", b) for b in BLOCKS)
    return make_problem(DOMAIN, STREAMS, init, goal, {"grasp": Generator(grasp), "ik": Generator(ik)})


def _keys(skeletons):
    return [tuple(map(str, sk.operators)) for sk in skeletons]


def test_a_round_builds_one_skeleton_now_and_the_rest_when_asked(monkeypatch):
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    built = []
    real = plans.SkeletonBuilder.build

    def counting(self, *a, **kw):
        built.append(1)
        return real(self, *a, **kw)

    monkeypatch.setattr(plans.SkeletonBuilder, "build", counting)
    prob = _any_block()
    eager = generate_skeletons(prob.domain, prob.streams, prob.pddl, k=5).skeletons
    assert len(eager) == len(BLOCKS)
    built.clear()
    src = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 5, 8, 60.0)
    assert src.plan_round()
    assert len(built) == 1 and src.seen == 1
    first = next(src)
    assert len(built) == 1                     # handed out what was built: nothing more yet
    second = next(src)
    assert len(built) == 2
    rest = list(src)
    assert _keys([first, second] + rest) == _keys(eager)
    assert not src.plan_round()                # max_k reached: the rounds are over


def test_what_needs_the_whole_round_builds_it_first(monkeypatch):
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    prob = _any_block()
    src = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 5, 8, 60.0)
    src.plan_round()
    assert src.ready() == len(BLOCKS) and src.seen == len(BLOCKS)
