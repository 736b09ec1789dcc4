"""Probes: the blame a skeleton's later steps will meet, asked at the root state up front.

A step that failed naming what stood in its way (`Failure.culprits`) right below a discrete
decision on real inputs (the robot's hand probe `sample-grasp(box0 #d)` below the grasp
direction of box0) depends on nothing but that choice and where things stand. Such a step
of another subject (`sample-grasp(box6 #d)`) would meet its own obstructions only once the
search got that deep: on clutter of 9 every skeleton that moved box0's and box3's blockers
failed on box6's grasp, whose blockers were never blamed since few descents reached it.

So once a step of a stream has failed that way, every instance of the same pattern in each
opened skeleton (the decision step, its inputs all real, and the steps of the next depth up
to one of that stream, no action among them) is run at the root state, every choice of the
decision in turn. When none gets past it (every side closed), what the failures named is
confirmed exactly as the tree's own rule would once every choice failed there
(search/blame.py `BlameBook.blocked`): at the root every initial fact stands. A probe whose
step is not deterministic, or that cannot bind its inputs, says nothing. Each instance is
probed once per search (its inputs are real, the root state is one).
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Any, Callable

from treetamp.search.blame import BlameBook
from treetamp.search.interfaces import Failure, StepRunner
from treetamp.search.nodes import Node, Segment
from treetamp.skeleton.types import ActionStep, Step, StreamStep, is_placeholder


def _pattern(segments: tuple[Segment, ...], level: int, stream: str) -> tuple[Step, list[Step]] | None:
    """(decision step, the steps to run after it) when depth `level` is a discrete decision on
    real inputs and depth `level + 1` reaches a step of `stream` through streams fed only by
    that decision and real objects; None otherwise."""
    if level + 1 >= len(segments):
        return None
    seg, nxt = segments[level], segments[level + 1]
    if seg.kind != "decision" or seg.decision is None or seg.decision.kind != "discrete":
        return None
    d = seg.steps[0]
    if not isinstance(d, StreamStep) or any(is_placeholder(x) for x in d.inputs):
        return None
    known = set(d.outputs)
    run: list[Step] = []
    for step in nxt.steps:
        if isinstance(step, ActionStep) or not isinstance(step, StreamStep):
            return None
        if any(is_placeholder(x) and x not in known for x in step.inputs):
            return None
        run.append(step)
        if step.stream == stream:
            return d, run
        known |= set(step.outputs)
    return None


class Prober:
    """Runs the probes of one search (see the module doc)."""

    def __init__(self, runner: StepRunner, book: BlameBook, rng: Callable[[], Any]) -> None:
        self.runner = runner
        self.book = book
        self._rng = rng
        self.streams: set[str] = set()        # streams whose failures named something
        self._done: set[tuple[str, str]] = set()   # (decision step, stream) probed
        self._branches: list[Node] = []
        self._standing = getattr(runner, "standing", None)
        self._root: Any = None
        self.runs = 0                         # steps run by probes (for tests and stats)

    def opened(self, branch: Node) -> None:
        """A skeleton opened: probe its patterns of the streams already known to name."""
        self._branches.append(branch)
        for stream in sorted(self.streams):
            self._probe_branch(branch, stream)

    def failed(self, node: Node, step: Step, failure: Failure) -> None:
        """A step failed at `node`: a new probing stream if it fits the pattern and named."""
        if not getattr(failure, "culprits", ()) or not isinstance(step, StreamStep):
            return
        if step.stream in self.streams or self._standing is None:
            return
        segs = node.branch.segments
        if node.level < 1 or _pattern(segs, node.level - 1, step.stream) is None:
            return
        self.streams.add(step.stream)
        for branch in self._branches:
            self._probe_branch(branch, step.stream)

    def _probe_branch(self, branch: Node, stream: str) -> None:
        segs = branch.branch.segments
        for level in range(len(segs) - 1):
            got = _pattern(segs, level, stream)
            if got is None:
                continue
            d, run = got
            key = (str(d), stream)
            if key in self._done:
                continue
            self._done.add(key)
            self._probe(branch, d, segs[level], run)

    def _probe(self, branch: Node, d: StreamStep, seg: Segment, run: list[Step]) -> None:
        if self._root is None:
            self._root = self.runner.root_state()
        state = self._root
        try:
            if seg.decision.dynamic:
                choices = self.runner.choices(d, MappingProxyType({}), state)
                if isinstance(choices, Failure):
                    return
            else:
                choices = seg.decision.choices
            named: list[str] = []
            for choice in choices:
                out = self.runner.run(d, MappingProxyType({}), choice, state, self._rng())
                self.runs += 1
                if not out.ok:
                    if not out.deterministic:
                        return
                    continue                      # a side this subject never offers
                bindings, at = dict(out.outputs), out.state if out.state is not None else state
                for step in run:
                    res = self.runner.run(step, MappingProxyType(bindings), None, at, self._rng())
                    self.runs += 1
                    if not res.ok:
                        if not res.deterministic:
                            return                # bad luck is possible: no conclusion
                        if isinstance(step, StreamStep) and step.stream == run[-1].stream:
                            named += list(getattr(res.failure, "culprits", ()) or ())
                        break
                    bindings.update(res.outputs)
                    if res.state is not None:
                        at = res.state
                else:
                    return                        # a choice got through: nothing is blocked
            standing = frozenset(self._standing(state))
        except Exception:  # noqa: BLE001 - a probe is advice: a runner that cannot say gives none
            return
        if named:
            self.book.blocked(run[-1], branch.branch.skeleton, named, standing)
