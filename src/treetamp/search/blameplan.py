"""Where a step stands in its skeleton, for blame (search/blame.py): which stream made each
placeholder, which action a step is for and what it read, the decision that anchors a
failure, and the Refutation pattern of a test."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

from treetamp.skeleton.types import ActionStep, Skeleton, Step, StreamStep, is_placeholder

# The action an obstruction's step was for: its name, (position, real object) of the
# arguments that identify it (the subject: `place` of `a`), and where its placeholders the
# step read or made come from: (stream, its inputs then outputs, each a real object or the
# int position of the action's argument), e.g. ("s-region", ("a", "table", 2)): a pose of
# `a` in `table`, not on the stove. None: the goal.
Made = tuple[tuple[str, tuple[str | int, ...]], ...]
Before = tuple[str, tuple[tuple[int, str], ...], Made] | None


@dataclass(frozen=True)
class Refutation:
    """A test that fails on every output of one stream instance, e.g. `t-region(a, ?, red)` on
    the poses of `s-region(a, grey)` (red cannot hold a block): the planner need not assume
    it. `inputs`: the test's inputs, each a real object or, for the one placeholder, the
    (stream, inputs) of the instance that makes it."""

    stream: str
    inputs: tuple[str | tuple[str, tuple[str, ...]], ...]
    # A generator on real inputs that gave nothing at all: certain, so the branches that
    # count on it are closed (a refuted test is only very likely false: its skeletons wait).
    certain: bool = False



# A sampled input of a stuck step's pattern (search/stuck.py): any value.
WILDCARD = "?"


def stuck_pattern(step: Step) -> Refutation | None:
    """A step that makes something from two or more real inputs (an object and where it
    is) and at least one sample, as a pattern over its samples; None for any other step."""
    if not isinstance(step, StreamStep) or step.negated or not step.outputs:
        return None
    real = [x for x in step.inputs if not is_placeholder(x)]
    if len(real) < 2 or len(real) == len(step.inputs):
        return None
    return Refutation(step.stream, tuple(WILDCARD if is_placeholder(x) else x for x in step.inputs))


def is_wildcard(r: Refutation) -> bool:
    return any(x == WILDCARD for x in r.inputs)


def matches(pattern: Refutation, stream: str, inputs) -> bool:
    """Whether a stream instance (its stream and input names) is one of a stuck pattern's."""
    inputs = tuple(inputs)
    return (stream == pattern.stream and len(inputs) == len(pattern.inputs)
            and all(p == WILDCARD or p == x for p, x in zip(pattern.inputs, inputs)))


def refutations_in(skeleton: Skeleton) -> set[Refutation]:
    """The Refutation patterns of the skeleton's tests and stuck-step patterns of its sampled
    steps (what a refuted pattern demotes)."""
    plan = Plan(skeleton)
    out = set()
    for op in skeleton.operators:
        r = plan.refutation(op)
        if r is not None:
            out.add(r)
        r = stuck_pattern(op)
        if r is not None:
            out.add(r)
    return out


class Plan:
    """One skeleton's operators, indexed for blame: who made each placeholder, which action
    each step is for."""

    def __init__(self, skeleton: Skeleton) -> None:
        self.skeleton = skeleton
        self.ops = skeleton.operators
        self.index = {id(op): i for i, op in enumerate(self.ops)}
        self.maker: dict[str, int] = {}
        for i, op in enumerate(self.ops):
            if isinstance(op, StreamStep):
                for o in op.outputs:
                    self.maker.setdefault(o, i)
        self._before: dict[int, tuple[Before, set]] = {}
        self._levels: dict[int, int] | None = None

    def levels(self, branch) -> dict[int, int]:
        """Operator index of each decision step -> the level of its depth (the same for every
        branch of this skeleton: segments follow from the runner's kinds)."""
        if self._levels is None:
            self._levels = {}
            for level, seg in enumerate(branch.segments):
                if seg.kind == "decision" and seg.decision is not None:
                    i = self.index.get(id(seg.steps[0]))
                    if i is not None:
                        self._levels[i] = level
        return self._levels

    def before(self, step: Step) -> tuple[Before, set]:
        """The action `step` is for, and the real arguments of every action that counts on
        it (a fact made of those only is the subject's own, never in its way).

        The actions that count on a stream are those taking what it made, directly or
        through other streams (a base sample is for the base move and the pick from it);
        on a test, the next action; an action counts on itself. The action it is *for* is the
        first of them whose real arguments meet the step's (the pick of `box0`, not the base
        move before it), else the first."""
        i = self.index.get(id(step))
        if i is None:
            return None, set()
        got = self._before.get(i)
        if got is not None:
            return got
        acts = _for_actions(self.ops, i)
        subject = {n for n in inputs_of(step) if not is_placeholder(n)}
        own = {a for act in acts for a in act.args if not is_placeholder(a)}
        act = next((a for a in acts if subject & set(a.args)), acts[0] if acts else None)
        if act is None:
            got = (None, own)
        else:
            real = [(j, a) for j, a in enumerate(act.args) if not is_placeholder(a)]
            fixed = tuple((j, a) for j, a in real if a in subject) or tuple(real)
            made = self._made(step, act)
            got = ((act.action, fixed, made) if fixed else None, own)
        self._before[i] = got
        return got

    def refutation(self, step: Step) -> Refutation | None:
        """The test as a Refutation pattern: one placeholder input, made by an instance on
        real inputs; None otherwise (two sampled inputs: the failure is about their pair)."""
        if not isinstance(step, StreamStep) or step.negated:
            return None
        holes = [x for x in step.inputs if is_placeholder(x)]
        if step.outputs:
            return None if holes else Refutation(step.stream, tuple(step.inputs), certain=True)
        if len(holes) != 1:
            return None
        k = self.maker.get(holes[0])
        if k is None:
            return None
        maker = self.ops[k]
        if len(maker.outputs) != 1 or any(is_placeholder(x) for x in maker.inputs):
            return None
        made = (maker.stream, tuple(maker.inputs))
        return Refutation(step.stream, tuple(made if x == holes[0] else x for x in step.inputs))

    def _made(self, step: Step, act: ActionStep) -> Made:
        """Where the action's placeholders that `step` read or made come from, as far as
        the action's own arguments and real objects can say it."""
        touched = set(inputs_of(step)) | set(step.outputs if isinstance(step, StreamStep) else ())
        position = {a: j for j, a in enumerate(act.args) if is_placeholder(a)}
        out = []
        for a, j in sorted(position.items(), key=lambda kv: kv[1]):
            k = self.maker.get(a)
            if a not in touched or k is None:
                continue
            maker = self.ops[k]
            entries: list[str | int] = []
            for x in maker.inputs + maker.outputs:
                if not is_placeholder(x):
                    entries.append(x)
                elif x in position:
                    entries.append(position[x])
                else:
                    break                # made from something the action does not name
            else:
                out.append((maker.stream, tuple(entries)))
        return tuple(dict.fromkeys(out))

    def anchor(self, step: Step, node: Any, child: Any) -> tuple[Any, Any]:
        """The nearest decision node the failed step depends on (through the placeholders it
        reads; the step itself, for a sampler), and its child on the way to the failure;
        (None, None) when the step depends on no decision."""
        i = self.index.get(id(step))
        levels = self.levels(node.branch)
        best = levels.get(i)                     # the failing step is itself a decision
        if best is None:
            todo = [n for n in inputs_of(step) if is_placeholder(n)]
            done: set[str] = set()
            while todo:
                name = todo.pop()
                if name in done:
                    continue
                done.add(name)
                j = self.maker.get(name)
                if j is None:
                    continue
                if j in levels:          # a decision: what it read was decided before it
                    best = levels[j] if best is None else max(best, levels[j])
                    continue
                todo += [n for n in inputs_of(self.ops[j]) if is_placeholder(n)]
        if best is None:
            return None, None
        below, at = child, node
        while at is not None and not (at.level == best and at.kind == "decision"):
            below, at = at, at.parent
        return (at, below) if at is not None else (None, None)


def _for_actions(ops: tuple, i: int) -> list[ActionStep]:
    """The actions that count on operator i (see Plan.before), in order."""
    op = ops[i]
    if isinstance(op, ActionStep):
        return [op]
    made = set(op.outputs)
    out = []
    for later in ops[i + 1:]:
        if isinstance(later, ActionStep):
            if not made:
                return [later]
            if made & set(later.args):
                out.append(later)
        elif made and made & set(later.inputs):
            made |= set(later.outputs)
    return out


def inputs_of(step: Step) -> Iterable[str]:
    return step.inputs if isinstance(step, StreamStep) else step.args
