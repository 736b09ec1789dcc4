"""Blame: which fact stood in the way of a failed step, whether that is right, and forgetting it.

An *obstruction* is an initial fluent fact that still held where a step failed, e.g.
`(AtPose b p-b)` of the block standing where `a` must go, with the action the failed step
was for (`before`: that action must come after the fact is undone). It is found from the
problem itself, not only from what a stream says:
- the step *read* it: every argument of the fact is among the step's real inputs
  (`t-cfree(a #p b p-b)` failing reads `(AtPose b p-b)`), or
- the failure *named* it: an argument of the fact is among `Failure.culprits` (the robot's
  hand probe, placements and IK name the box they hit),
and it is not the subject's own fact: a fact made only of the real arguments of the
actions that count on the step (`(AtPose b p-b)` for the grasp of b itself, or for a base
sample that serves it) is never in the way.

Blame must be right (issue 20): a step fed by a sample (a placement, a base, a generator's
draw) may fail on a fact by bad luck, and blamed at once a bystander opens futile
skeletons (block C on PDDLStream's 2-D blocked, the neighbours of an unreachable target).
So an obstruction is *confirmed* only when moving it is the way out:
- at once when the failed step depends on no decision;
- below the nearest decision the step depends on, if it is continuous (a sample): when at
  least CONFIRM_MIN of its children failed on it and they are at least CONFIRM_SHARE of its
  children (every placement in a taken region fails on the box in it; one sample in ten
  hits C);
- if it is discrete (the grasp direction of the hand probe): when every choice has been
  tried and none got past the step (a pocket whose open side a box closes; with a free
  side, moving the box that closes another is no way out: packing's boxes stand close).
A confirmed obstruction that does not help is *forgotten*: once its step has run
FORGET_AFTER times with the fact undone (the blocker moved) and never once passed, it
leaves the blame and is not confirmed again.

Refuted tests: a test on one placeholder, drawn by a stream instance on real inputs, that
failed on CONFIRM_MIN draws and never passed is taken as false on every draw of that
instance (no pose of `grey` lies in `red`): the skeleton source plans without assuming it.
Only for pure steps (no world, no fluents); refutations reorder, they never lose a plan.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any, Iterable

from treetamp.search.blameplan import Before, Plan, Refutation, inputs_of
from treetamp.skeleton.types import Skeleton, Step, StreamStep, is_placeholder

CONFIRM_MIN = 3
CONFIRM_SHARE = 0.5
FORGET_AFTER = 20

Fact = tuple[str, ...]
@dataclass(frozen=True)
class Obstruction:
    fact: Fact                    # the initial fluent fact in the way
    before: Before                # undo it before this action (None: at some point)
    stream: str                   # the step that failed on it
    subject: tuple[str, ...]      # that step's real inputs other than the fact's arguments


class Blame(Counter):
    """Blamed objects (counts, what skeleton scoring reads) with the confirmed obstructions
    behind them (`obstructions`: obstruction -> failures, what targeted questions read)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.obstructions: dict[Obstruction, int] = {}
        self.forgotten: set[Obstruction] = set()      # confirmed once, then shown not to help
        self.refuted: set[Refutation] = set()         # tests known false on a maker's outputs


@dataclass
class _Watch:
    tries: int = 0
    passes: int = 0


class BlameBook:
    """Obstructions seen, confirmed and forgotten during one search."""

    def __init__(self) -> None:
        self.blame = Blame()
        self.new = False                  # an obstruction was confirmed since the last look
        self.forgotten = self.blame.forgotten
        self._seen: dict[tuple[int, Obstruction], set[int]] = {}
        # (anchor, obstruction) -> the deepest level a failure that named it stood at
        self._seen_level: dict[tuple[int, Obstruction], int] = {}
        self._watch: dict[Obstruction, _Watch] = {}
        self._plans: dict[int, Plan] = {}
        self._tests: dict[Refutation, dict[int, set[int]]] = {}     # failures by anchor node
        self._passed: set[Refutation] = set()

    @property
    def watching(self) -> bool:
        """Some confirmed obstruction waits to show whether undoing it helps."""
        return bool(self._watch)

    @property
    def testing(self) -> bool:
        """Some test has failures that a pass would clear."""
        return bool(self._tests)

    # -- failures -----------------------------------------------------------------------
    def failed(self, step: Step, node: Any, child: Any, failure: Any, standing: frozenset | None,
               movable: frozenset | None, pure: bool = False, read: frozenset = frozenset()) -> None:
        """A step run at `node` failed (its terminal `child`): note what was in its way.
        `standing`: the initial fluent facts that still held there (None: the runner cannot
        say; the step's real inputs and culprits are then blamed as objects, as before).
        `pure`: the step's answer depends on its inputs alone (a test that may be refuted).
        `read`: the standing facts the step was given as its fluents (a stream's `:fluents`)."""
        skeleton = node.branch.skeleton
        culprits = tuple(getattr(failure, "culprits", ()) or ())
        if standing is None:
            self._objects_only(step, skeleton, culprits, movable)
            return
        plan = self._plan(skeleton)
        reason = getattr(failure, "reason", "")
        if pure and reason == "false":
            self._test_failed(step, plan, node, child)
        elif (pure and reason == "exhausted" and isinstance(step, StreamStep) and step.outputs
              and node.kind == "decision" and len(node.children) == 1
              and not any(is_placeholder(x) for x in step.inputs)):
            # The first draw of a generator (draws are shared by equal inputs): it gave nothing.
            r = Refutation(step.stream, tuple(step.inputs), certain=True)
            if r not in self.blame.refuted:
                self.blame.refuted.add(r)
                self.new = True
        before, own = plan.before(step)
        real = {n for n in inputs_of(step) if not is_placeholder(n)}
        named = set(culprits)
        anchor, below = plan.anchor(step, node, child)
        # A step that depends on no decision and names no culprit: its inputs are fixed, so
        # only the fluent facts it was given can change its answer (PDDLStream's fluent
        # example: `sample-pickable b1` refuses while b2 is on the table). Those facts read.
        fluent_read = read if anchor is None and not named else frozenset()
        found = []
        for f in standing:
            args = set(f[1:])
            if not args or args <= own:
                continue
            if args <= real or args & named or f in fluent_read:
                found.append(Obstruction(f, before, step.name, tuple(sorted(real - args))))
        discrete = anchor is not None and anchor.segment.decision.kind == "discrete"
        for ob in found:
            if ob in self.blame.obstructions:
                self._add(ob)
            elif ob in self.forgotten:
                continue
            elif anchor is None:
                self._confirm(ob)
            else:
                seen = self._seen.setdefault((anchor.id, ob), set())
                seen.add(below.id)
                key = (anchor.id, ob)
                self._seen_level[key] = max(self._seen_level.get(key, node.level), node.level)
                if not discrete and len(seen) >= CONFIRM_MIN and \
                        len(seen) >= CONFIRM_SHARE * len(anchor.children):
                    self._confirm(ob)
        if discrete:
            self._choices_done(anchor, node.level)

    def blocked(self, step: Step, skeleton: Skeleton, culprits: Iterable[str],
                standing: frozenset) -> None:
        """A probe (search/probe.py) ran every choice of the discrete decision `step` depends
        on at the root state, and none got past `step`; `culprits`: what its failures named.
        Confirmed as `_choices_done` would once every choice failed there (at the root every
        initial fact stands)."""
        before, own = self._plan(skeleton).before(step)
        real = {n for n in inputs_of(step) if not is_placeholder(n)}
        named = set(culprits)
        for f in sorted(standing):
            args = set(f[1:])
            if args and not args <= own and (args <= real or args & named):
                ob = Obstruction(f, before, step.name, tuple(sorted(real - args)))
                if ob not in self.blame.obstructions and ob not in self.forgotten:
                    self._confirm(ob)

    def _choices_done(self, anchor: Any, level: int) -> None:
        """A discrete decision (the grasp direction) whose every choice has been tried and
        failed before passing `level`: what its failures named is confirmed. One choice that
        passed (a free side) and moving the box in front of another is no way out."""
        choices = anchor.decision_choices()
        if choices is None or len(anchor.children) < len(choices):
            return
        named = [ob for (a, ob) in self._seen if a == anchor.id and ob not in self.blame.obstructions
                 and ob not in self.forgotten]
        if not named:
            return
        # Past the step that named it, not past this failure's: the last choice may fail
        # earlier (a side the box's shape rules out fails at the decision itself), and the
        # choices that failed on the named step then stand one level deeper than it.
        level = max([level] + [self._seen_level.get((anchor.id, ob), level) for ob in named])
        if any(n.level > level for n in anchor.walk()):
            for ob in named:
                del self._seen[(anchor.id, ob)]          # a choice got through: never confirmed
                self._seen_level.pop((anchor.id, ob), None)
            return
        for ob in named:
            self._confirm(ob)

    def _test_failed(self, step: Step, plan: "Plan", node: Any, child: Any) -> None:
        r = plan.refutation(step)
        if r is None or r in self.blame.refuted or r in self._passed:
            return
        anchor, below = plan.anchor(step, node, child)
        if anchor is None:
            return                       # no sample: decided before planning, or deterministic
        # Samples that failed this test, whichever node drew them; one pass and it is not
        # refuted (`passed`). The share rule of obstructions does not apply: the samples that
        # failed earlier on another test never came to this one.
        seen = self._tests.setdefault(r, {}).setdefault(0, set())
        seen.add(below.id)
        if len(seen) >= CONFIRM_MIN:
            self.blame.refuted.add(r)
            self.new = True

    def passed(self, step: Step, node: Any) -> None:
        """A test that some failures count against passed once: it is not refuted."""
        if not self._tests or not isinstance(step, StreamStep) or step.outputs:
            return
        r = self._plan(node.branch.skeleton).refutation(step)
        if r is not None and r in self._tests:
            self._passed.add(r)
            del self._tests[r]

    def ran(self, step: Step, ok: bool, standing_of) -> None:
        """Every step run: a confirmed obstruction's step with its fact undone counts towards
        whether undoing it helps. `standing_of()` gives the standing facts (asked lazily)."""
        if not self._watch:
            return
        watched = [ob for ob in self._watch if ob.stream == step.name]
        if not watched:
            return
        real = {n for n in inputs_of(step) if not is_placeholder(n)}
        standing = None
        for ob in watched:
            if not set(ob.subject) <= real:
                continue
            if standing is None:
                standing = standing_of()
                if standing is None:
                    return
            if ob.fact in standing:
                continue
            w = self._watch[ob]
            w.tries += 1
            w.passes += ok
            if w.passes == 0 and w.tries >= FORGET_AFTER:
                self._forget(ob)

    # -- bookkeeping ---------------------------------------------------------------------
    def _confirm(self, ob: Obstruction) -> None:
        self.blame.obstructions[ob] = 0
        self._watch[ob] = _Watch()
        self.new = True
        self._add(ob)

    def _add(self, ob: Obstruction) -> None:
        self.blame.obstructions[ob] += 1
        for a in ob.fact[1:]:
            self.blame[a] += 1

    def _forget(self, ob: Obstruction) -> None:
        n = self.blame.obstructions.pop(ob)
        self._watch.pop(ob, None)
        self.forgotten.add(ob)
        for a in ob.fact[1:]:
            self.blame[a] -= n
            if self.blame[a] <= 0:
                del self.blame[a]

    def _objects_only(self, step: Step, skeleton: Skeleton, culprits: tuple, movable) -> None:
        """A runner that cannot say which facts stand: blame the step's real inputs and its
        culprits that the branch never acts on (and that some action could move)."""
        acted = skeleton.acted_on
        for name in dict.fromkeys(tuple(inputs_of(step)) + culprits):
            if not is_placeholder(name) and name not in acted and (movable is None or name in movable):
                if name not in self.blame:
                    self.new = True
                self.blame[name] += 1

    def _plan(self, skeleton: Skeleton) -> "Plan":
        key = id(skeleton)
        got = self._plans.get(key)
        if got is None or got.skeleton is not skeleton:
            got = self._plans[key] = Plan(skeleton)
        return got
