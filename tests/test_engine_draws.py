"""A generator's draws as values: each draw the value it was when yielded, even when the
generator yields one container changed in place (PDDLStream's rmmp `s-forward`)."""
from __future__ import annotations

import numpy as np

from treetamp.engine import make_problem, solve

DOMAIN = """
(define (domain draws)
  (:requirements :strips)
  (:predicates (Seed ?s) (Cand ?x) (Good ?x) (Done))
  (:action finish :parameters (?x)
    :precondition (and (Good ?x))
    :effect (Done)))
"""
STREAMS = """
(define (stream draws)
  (:stream sample :inputs (?s) :domain (Seed ?s) :outputs (?x) :certified (Cand ?x))
  (:stream good :inputs (?x) :domain (Cand ?x) :certified (Good ?x)))
"""


def _problem(sample, init_extra=()):
    init = [("Seed", "s0")] + list(init_extra)
    return make_problem(DOMAIN, STREAMS, init, ("Done",),
                        {"sample": sample, "good": lambda x: x[0] >= 3})


def test_a_container_changed_in_place_between_yields_gives_a_new_value_each_draw():
    buf = [0]

    def sample(s):
        for i in range(10):         # one list, changed in place and yielded again and again
            buf[0] = i
            yield (buf,)

    sol = solve(_problem(sample), time_limit=5.0, seed=0)
    assert sol.solved, (sol.stop_reason, sol.failures)
    (action,) = sol.plan
    # The plan's value is the list as it was yielded (a copy), which later draws leave alone.
    assert action.args[0] is not buf and action.args[0][0] >= 3


def test_a_known_value_yielded_keeps_its_identity():
    start = np.array([5.0])

    def sample(s):
        yield (start,)              # an initial object: the same object, not a copy

    sol = solve(_problem(sample, [("Cand", start)]), time_limit=5.0, seed=0)
    assert sol.solved
    assert sol.plan[0].args[0] is start


def test_the_last_draw_of_a_generator_known_to_have_stopped_says_so():
    from treetamp.engine.runner import StreamMapRunner
    from treetamp.skeleton.types import StreamStep

    def sample(s):
        yield ([1],)                # one value, then StopIteration

    runner = StreamMapRunner(_problem(sample))
    step = StreamStep("sample", ("s0",), ("#x0",))
    root = runner.root_state()
    first = runner.run(step, {}, 0, root, None)
    assert first.ok and not first.exhausted         # the generator has not said it stopped
    second = runner.run(step, {}, 1, root, None)
    assert not second.ok and second.exhausted
    again = runner.run(step, {}, 0, root, None)     # another node, the same inputs
    assert again.ok and again.exhausted and again.outputs["#x0"] == [1]


def test_a_decision_whose_draw_is_the_last_makes_no_more_children():
    from treetamp.search import Decision, RandomPolicy, SearchConfig
    from treetamp.search.expand import Expander
    from treetamp.search.failures import FailureLog
    from treetamp.search.interfaces import Outcome
    from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

    class Last:
        def root_state(self):
            return frozenset()

        def decision(self, step):
            return Decision("continuous", dim=0) if isinstance(step, StreamStep) else None

        def run(self, step, bindings, choice, state, rng):
            if isinstance(step, StreamStep):
                return Outcome(True, {"#x0": 7}, exhausted=True)
            return Outcome(True, state=state)

    gen, act = StreamStep("sample", ("s0",), ("#x0",)), ActionStep("finish", ("#x0",))
    ex = Expander(Last(), RandomPolicy(), np.random.default_rng(0), SearchConfig(),
                  FailureLog(10))
    root = ex.make_root()
    branch = ex.open_branch(root, Skeleton((act,), (gen, act)))
    decision = branch.children[0]
    assert decision.kind == "decision" and not decision.exhausted
    child = ex.new_child(decision)
    assert child is not None and decision.exhausted
