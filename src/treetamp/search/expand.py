"""NEW-CHILD (alg. 3): ask the policy, run the depth's steps through the runner, make the child.

Also where branches are opened, so that every node is born in one place with one id counter.
"""
from __future__ import annotations

import math
from dataclasses import replace
from types import MappingProxyType
from typing import Any

import numpy as np

from treetamp.search.blame import Blame, BlameBook
from treetamp.search.config import SearchConfig
from treetamp.search.failures import FailureLog
from treetamp.search.interfaces import Failure, Outcome, Policy, StepRunner
from treetamp.search.nodes import Branch, Node, NodeKind, Segment, segment_operators, skeleton_text
from treetamp.search.probe import Prober
from treetamp.search.reward import reward
from treetamp.search.stuck import StuckBook
from treetamp.skeleton.types import Skeleton, Step, StreamStep, is_placeholder

_NOT_STARTED = object()


def derive_rng(rng: np.random.Generator) -> np.random.Generator:
    """An independent generator drawn deterministically from `rng` (same seed, same children)."""
    try:
        return rng.spawn(1)[0]
    except (AttributeError, TypeError, ValueError):  # a generator without a SeedSequence
        return np.random.default_rng(int(rng.integers(2**63)))


def step_inputs(step: Step) -> tuple[str, ...]:
    return step.inputs if isinstance(step, StreamStep) else step.args


def step_outputs(step: Step) -> tuple[str, ...]:
    return step.outputs if isinstance(step, StreamStep) else ()


def describe_inputs(step: Step, bindings: Any) -> tuple[str, ...]:
    """Inputs as text for a failure record: `#g0=<value>` for placeholders, names otherwise."""
    out = []
    for name in step_inputs(step):
        if is_placeholder(name):
            text = repr(bindings.get(name, "<unbound>"))
            out.append(f"{name}={text if len(text) <= 60 else text[:57] + '...'}")
        else:
            out.append(name)
    return tuple(out)


def _clean_cost(cost: Any) -> float:
    """A runner's motion cost as a usable number: NaN and negatives count as no motion."""
    try:
        c = float(cost)
    except (TypeError, ValueError):
        return 0.0
    return c if c >= 0 and not math.isnan(c) else 0.0


class Expander:
    """Creates nodes: the root, branches, and children through the runner and the policy."""

    def __init__(self, runner: StepRunner, policy: Policy, rng: np.random.Generator,
                 config: SearchConfig, failures: FailureLog) -> None:
        self.runner = runner
        self.policy = policy
        self.config = config
        self.failures = failures
        # Two independent streams: the policy's draws do not shift when a stream draws more.
        self.policy_rng = derive_rng(rng)
        self._runner_rng = derive_rng(rng)
        self._root_state: Any = _NOT_STARTED
        self.nodes = 0
        # What stood in the way of failed steps (search/blame.py; mcts._Skeletons reads it).
        self.book = BlameBook()
        self._standing = getattr(runner, "standing", None)
        self._movable = getattr(runner, "movable", None)
        self._pure = getattr(runner, "pure", None)
        self._reads = getattr(runner, "reads", None)
        # Blame a skeleton's later steps will meet, asked at the root state (search/probe.py).
        self.prober = Prober(runner, self.book, lambda: derive_rng(self._runner_rng))
        # Sampled steps on an object where it stands that never get through (search/stuck.py);
        # only with a runner that says what the goal names (a target is never given up).
        goal = getattr(runner, "goal_objects", None)
        self.stuck = StuckBook(goal()) if callable(goal) else None

    @property
    def blame(self) -> Blame:
        return self.book.blame

    @property
    def new_blame(self) -> bool:
        return self.book.new

    @new_blame.setter
    def new_blame(self, value: bool) -> None:
        self.book.new = value

    def _node(self, kind: NodeKind, parent: Node | None, **fields: Any) -> Node:
        node = Node(id=self.nodes, kind=kind, parent=parent,
                    depth=0 if parent is None else parent.depth + 1, **fields)
        self.nodes += 1
        if parent is not None:
            parent.children.append(node)
        return node

    def make_root(self) -> Node:
        return self._node("root", None)

    def open_branch(self, root: Node, skeleton: Skeleton) -> Node:
        """A new skeleton node under the root, with its first depth already in place."""
        if self._root_state is _NOT_STARTED:
            self._root_state = self.runner.root_state()
        segments = segment_operators(skeleton.operators, self.runner.decision)
        branch = Branch(skeleton, segments, index=len(root.children))
        sk = self._node("skeleton", root, branch=branch, state=self._root_state,
                        step=skeleton_text(skeleton))
        self._advance(sk, level=0, bindings={}, state=self._root_state, cost=0.0, decision=None)
        if self.config.failure_guided:
            self.prober.opened(sk)
        return sk

    def new_child(self, node: Node) -> Node | None:
        """Alg. 3. None only when the policy declines (returns None).

        A declined continuous node stops expanding. A declined discrete node with untried
        choices is *deferred*: its pruned choices wait until every child it has is dead, so a
        wrong heuristic slows the search but never makes it incomplete.
        """
        seg = node.segment
        assert seg is not None, "only decision and transition nodes make children"
        choice = None
        if seg.kind == "decision":
            if seg.decision.dynamic and node.choices is None:
                failed = self._ask_choices(node, seg)
                if failed is not None:
                    return failed
            choice = self._propose(node, seg)
            if choice is None:
                untried = (seg.decision.kind == "discrete"
                           and len(node.children) < len(node.decision_choices() or ()))
                if untried:
                    node.deferred = True
                else:
                    node.exhausted = True
                return None
        bindings = dict(node.bindings)
        state, cost = node.state, node.motion_cost
        repeatable = True
        guided = self.config.failure_guided
        for step in seg.steps:
            outcome = self._run(step, bindings, choice, state)
            cost += _clean_cost(outcome.motion_cost)
            repeatable = repeatable and outcome.deterministic
            failure = self._check(step, outcome, bindings)
            if guided and self.stuck is not None:
                stuck = self.stuck.ran(step, failure)
                if stuck is not None:
                    self.blame.refuted.add(stuck)
                    self.book.new = True
            if guided and self.book.watching:
                self.book.ran(step, failure is None, lambda s=state: self._standing_at(s))
            if guided and failure is None and self.book.testing:
                self.book.passed(step, node)
            if failure is not None:
                self._attempt_done(node, seg, repeatable)
                if outcome.exhausted and seg.kind == "decision":
                    node.exhausted = True      # a generator that stopped: no later draw
                self.failures.add(failure)
                self._press(node, failure, own_sample=seg.kind == "decision" and step is seg.steps[0])
                r = reward(node.level, node.branch.depth_total, cost, False, self.config)
                terminal = self._node("terminal", node, branch=node.branch, level=node.level,
                                      bindings=bindings, state=state, motion_cost=cost,
                                      decision=choice, step=str(step), failure=failure,
                                      reward=r, value=r, alive=False)
                if guided:
                    standing = self._standing_at(state)
                    self.book.failed(step, node, terminal, failure, standing, self._movable,
                                     self._pure is not None and self._pure(step),
                                     self._read(step, standing))
                    self.prober.failed(node, step, failure)
                return terminal
            bindings.update(outcome.outputs)
            if outcome.exhausted and seg.kind == "decision" and step is seg.steps[0]:
                node.exhausted = True          # the generator's last draw: no later one
            if outcome.state is not None:  # None: the step left the world as it was
                state = outcome.state
        self._attempt_done(node, seg, repeatable)
        return self._advance(node, node.level + 1, bindings, state, cost, choice)

    @staticmethod
    def _press(node: Node, failure: Failure, own_sample: bool = False) -> None:
        """A failure naming an object this branch set down presses the sample that chose where.

        Not when the failed step is `node`'s own sample (`own_sample`): its own widening
        answers first. Random placements on kitchen's shared sink otherwise pressed the other
        box's spot at each near miss (kitchen-demo, random policy: 550 -> 3 093 iterations)."""
        named = set(getattr(failure, "culprits", ()) or ())
        if not named or own_sample:
            return
        up = node
        while up is not None and up.kind in ("decision", "transition"):
            seg = up.segment
            if (seg is not None and seg.kind == "decision" and seg.decision is not None
                    and seg.decision.kind == "continuous"):
                ins = step_inputs(seg.steps[0])
                if ins and ins[0] in named and not any(is_placeholder(x) for x in ins):
                    if up is not node:
                        up.pressure += 1
                    return
            up = up.parent

    def _read(self, step: Step, standing: frozenset | None) -> frozenset:
        """The standing facts `step` was given as its fluents, if the runner can say (its
        `reads(step)`: the predicates of the fluent facts a step receives)."""
        if standing is None or self._reads is None:
            return frozenset()
        try:
            wanted = self._reads(step)
        except Exception:  # noqa: BLE001 - blame is advice
            return frozenset()
        return frozenset(f for f in standing if f[0] in wanted) if wanted else frozenset()

    def _standing_at(self, state: Any) -> frozenset | None:
        """The initial fluent facts still true at `state`, if the runner can say (its
        `standing(state)`); None otherwise."""
        if self._standing is None:
            return None
        try:
            return frozenset(self._standing(state))
        except Exception:  # noqa: BLE001 - blame is advice: a runner that cannot say gives none
            return None

    def _ask_choices(self, node: Node, seg: Segment) -> Node | None:
        """A list function's choices, asked once per node; a failed call ends the node."""
        step = seg.steps[0]
        ask = getattr(self.runner, "choices", None)
        try:
            got = (ask(step, MappingProxyType(node.bindings), node.state) if ask is not None else
                   Failure(step.name, "no-choices", describe_inputs(step, node.bindings),
                           "the runner has no choices() for a dynamic decision"))
        except Exception as exc:  # noqa: BLE001 - the contract says runners do not raise
            got = Failure(step.name, "exception", describe_inputs(step, node.bindings),
                          f"{type(exc).__name__}: {exc}")
        if isinstance(got, Failure):
            node.choices = ()
            node.exhausted = True
            self.failures.add(got)
            r = reward(node.level, node.branch.depth_total, node.motion_cost, False, self.config)
            return self._node("terminal", node, branch=node.branch, level=node.level,
                              bindings=dict(node.bindings), state=node.state,
                              motion_cost=node.motion_cost, step=str(step), failure=got,
                              reward=r, value=r, alive=False)
        node.choices = tuple(got)
        return None

    @staticmethod
    def _attempt_done(node: Node, seg: Segment, repeatable: bool) -> None:
        if seg.kind == "transition" and repeatable:
            node.exhausted = True  # every step said it is deterministic: a retry repeats this one

    def _advance(self, parent: Node, level: int, bindings: dict[str, Any], state: Any,
                 cost: float, decision: Any) -> Node:
        """The node standing before depth `level`, or the success terminal after the last."""
        branch = parent.branch
        assert branch is not None
        if level >= branch.depth_total:
            r = reward(level, branch.depth_total, cost, True, self.config)
            return self._node("terminal", parent, branch=branch, level=level, bindings=bindings,
                              state=state, motion_cost=cost, decision=decision, success=True,
                              reward=r, value=r, alive=False)
        seg: Segment = branch.segments[level]
        return self._node(seg.kind, parent, branch=branch, level=level, bindings=bindings,
                          state=state, motion_cost=cost, decision=decision, step=seg.text)

    def _propose(self, node: Node, seg: Segment) -> Any:
        decision = seg.decision
        assert decision is not None
        if decision.draws:
            return len(node.children)   # a generator: the i-th child is its i-th draw
        if decision.dynamic:
            decision = replace(decision, choices=node.choices or ())
        step = seg.steps[0]
        tried = node.tried()
        # A policy that looks at the world (a learned view of the boxes where they stand now)
        # sees it at this node's state.
        enter = getattr(self.runner, "enter", None)
        if enter is not None and getattr(self.policy, "reads_world", False):
            enter(node.state)
        look_ahead = getattr(self.policy, "look_ahead", None)
        if look_ahead is not None:
            look_ahead(node.branch.steps_after(node.level))
        if node.deferred:
            # Everything the policy wanted was tried and failed: now the pruned choices.
            fallback = getattr(self.policy, "fallback", None)
            choice = (fallback(step, decision, MappingProxyType(node.bindings), tried, self.policy_rng)
                      if fallback is not None else None)
            if choice is None:
                choice = next(c for c in decision.choices if c not in tried)
        else:
            choice = self.policy.propose(step, decision, MappingProxyType(node.bindings), tried,
                                         self.policy_rng)
        if decision.kind == "discrete" and choice is not None:
            # A policy bug would silently corrupt EXPAND-TEST's count of untried choices.
            if choice not in decision.choices:
                raise ValueError(f"policy {self.policy.name!r} proposed {choice!r}, "
                                 f"not one of {decision.choices!r} for {step}")
            if choice in tried:
                raise ValueError(f"policy {self.policy.name!r} proposed {choice!r} again for {step}")
        return choice

    def _run(self, step: Step, bindings: dict[str, Any], choice: Any, state: Any) -> Outcome:
        missing = [n for n in step_inputs(step) if is_placeholder(n) and n not in bindings]
        if missing:  # the stream plan is out of order: report it, never call the stream
            return Outcome(ok=False, deterministic=True, failure=Failure(
                step.name, "unbound-input", describe_inputs(step, bindings),
                f"no value yet for {' '.join(missing)}"))
        try:
            outcome = self.runner.run(step, MappingProxyType(bindings), choice, state,
                                      derive_rng(self._runner_rng))
        except Exception as exc:  # the contract says runners do not raise; survive if one does
            return Outcome(ok=False, failure=Failure(
                step.name, "exception", describe_inputs(step, bindings),
                f"{type(exc).__name__}: {exc}"))
        return outcome

    def _check(self, step: Step, outcome: Outcome, bindings: dict[str, Any]) -> Failure | None:
        """The failure this outcome stands for, or None when the step really succeeded."""
        if not outcome.ok:
            f = outcome.failure
            if f is None:
                return Failure(step.name, "failed", describe_inputs(step, bindings))
            if not f.step or not f.inputs:  # every record names its stream and inputs
                f = replace(f, step=f.step or step.name,
                            inputs=f.inputs or describe_inputs(step, bindings))
            return f
        missing = [o for o in step_outputs(step) if o not in outcome.outputs]
        if missing:
            return Failure(step.name, "missing-output", describe_inputs(step, bindings),
                           f"the step bound nothing to {' '.join(missing)}")
        return None

