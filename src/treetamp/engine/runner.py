"""The StepRunner of any stream map: streams call their Python callables, actions update facts.

The world state of a node is its set of fluent facts (predicates some action changes), over
the skeleton's names; a stream with `:fluents` receives them with the node's values bound.
Calls on the same inputs are made once (a function's result, a test's verdict, a list) or
drawn once (a generator's i-th value), as PDDLStream does, so the tree may revisit inputs
for free. A problem may also bring a `world` (anything with save() and restore(token), e.g.
a simulator) and `actions` (action name -> callable that applies it to the world): the
state is then (facts, world token), restored before every step. Nothing here imports a
simulator.

Every call of user code goes through `_user`: the solve's Budget (a call past the deadline
is not made, one that overruns it is interrupted: reason "timeout") and, while solves
overlap, the watch on the global generators (engine/globalrng.py).
"""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Mapping

from treetamp.engine.actions import ActionSteps, fluent_forall_delete
from treetamp.engine.answers import StreamAnswers, why as _why
from treetamp.engine.budget import Budget, Overrun, StreamTimeout
from treetamp.engine.globalrng import GlobalGenerators
from treetamp.engine.kinds import Failed, Generator, ListFn, Sampler, Test, repeats
from treetamp.engine.problem import Problem
from treetamp.lang.ast import Atom, Increase, Literal, subeffects, subformulas
from treetamp.lang.semantics import FactIndex, fact
from treetamp.search.interfaces import Decision, Failure, Outcome
from treetamp.skeleton.types import ActionStep, Step, StreamStep, is_placeholder

_DRAW = Decision("continuous", dim=0)
_LIST = Decision("discrete", dynamic=True)


class _Draws:
    """One generator on one input: what it gave so far, in order."""

    __slots__ = ("it", "got", "done", "failure")

    def __init__(self, it) -> None:
        self.it, self.got, self.done = it, [], False
        self.failure: tuple[str, str] | None = None      # (reason, detail) that ended it


class StreamMapRunner(ActionSteps, StreamAnswers):
    def __init__(self, problem: Problem, budget: Budget | None = None,
                 generators: GlobalGenerators | None = None) -> None:
        self.p = problem
        self.budget = budget if budget is not None else Budget()
        self._generators = generators
        self.table = problem.table
        dom = problem.domain
        self.fluent_predicates = {e.atom.predicate for a in dom.actions for e in subeffects(a.effects)
                                 if isinstance(e, Literal)}
        init = [fact(a) for a in problem.pddl.init]
        self._root = frozenset(f for f in init if f[0] in self.fluent_predicates)
        self._static = FactIndex(f for f in init if f[0] not in self.fluent_predicates)
        # Objects some action could change a fact of: the only ones a failure can blame.
        self.movable = frozenset(a for f in self._root for a in f[1:])
        self._actions = {a.name: a for a in dom.actions}
        # Plain: literals, costs and universal deletes of fluents (the place-pick guard's).
        self._plain = {a.name: all(isinstance(e, (Literal, Increase)) or fluent_forall_delete(
                                       e, self.fluent_predicates) for e in a.effects)
                       for a in dom.actions}
        self._objects = None
        self._memo: dict[tuple, Any] = {}       # (stream, input names) -> result
        self.calls: dict[str, int] = {}          # stream -> calls of its callable
        self.world = problem.world
        self.world_actions = problem.actions or {}
        self._action_motion = problem.motion_cost == "actions"
        # The token the world was last restored to, with no stream or action code run since
        # (a policy's look at a node, then the node's first step): restoring it again is
        # skipped. None: unknown.
        self._at = None
        if self.world is not None:
            self._root = (self._root, self.world.save())

    # -- the StepRunner contract ----------------------------------------------------------
    @staticmethod
    def _why(exc: Exception) -> tuple[str, str]:
        return _why(exc)

    def root_state(self) -> frozenset:
        return self._root

    def root_facts(self) -> frozenset:
        """The initial fluent facts (the root state without its world token)."""
        return self._root[0] if self.world is not None else self._root

    def standing(self, state) -> frozenset:
        """The initial fluent facts still true at `state` (what a failure's blame may name)."""
        return (state[0] if self.world is not None else state) & self.root_facts()

    def goal_objects(self) -> frozenset:
        """The objects the goal names: a step on one of them is never given up as stuck."""
        return frozenset(a for atom in subformulas(self.p.pddl.goal) if isinstance(atom, Atom)
                         for a in atom.args if not str(a).startswith("?"))

    def pure(self, step: Step) -> bool:
        """Whether the step's answer depends on its inputs alone: a stream without fluents,
        in a problem without a world (a simulator's streams read where things stand)."""
        if self.world is not None or not isinstance(step, StreamStep):
            return False
        kind = self.p.stream_map.get(step.stream)
        return kind is not None and not kind.fluents

    def reads(self, step: Step) -> frozenset:
        """The predicates of the fluent facts `step` receives (its stream's `:fluents`)."""
        if not isinstance(step, StreamStep):
            return frozenset()
        return frozenset(self.p.streams.stream(step.stream).fluents)

    def decision(self, step: Step) -> Decision | None:
        if isinstance(step, StreamStep) and not step.negated:
            kind = self.p.stream_map.get(step.stream)
            if isinstance(kind, Generator):
                return _DRAW
            if isinstance(kind, Sampler):
                return Decision("continuous", dim=kind.dim)
            if isinstance(kind, ListFn):
                return _LIST
        return None

    def choices(self, step: StreamStep, bindings: Mapping[str, Any], state):
        kind = self.p.stream_map[step.stream]
        values, key = self._inputs(step, bindings, state, kind)
        got = self._memo.get(key) if kind.memo else None
        if got is None:
            self._restore(state)
            self._at = None
            try:
                raw = self._call(step.stream, kind, values, state, bindings, None)
                raw = [] if raw is None else list(raw)
                got = _Choices(raw if kind.map is not None else self._items(step, raw),
                               kind.map is not None)
            except StreamTimeout as exc:      # not kept: the budget, not the inputs, ended it
                return Failure(step.stream, "timeout", tuple(step.inputs), str(exc))
            except Exception as exc:  # noqa: BLE001 - a crash is this call's failure
                reason, detail = _why(exc)
                got = Failure(step.stream, reason, tuple(step.inputs), detail)
            self._memo[key] = got
        if isinstance(got, Failure):
            return got
        if not got.items:
            return Failure(step.stream, "empty", tuple(step.inputs), "the list function returned no choice")
        return got.shown

    def run(self, step: Step, bindings: Mapping[str, Any], choice: Any, state, rng) -> Outcome:
        self._restore(state)
        self._at = None                 # the step's own code may move the world
        if isinstance(step, ActionStep):
            return self._action(step, bindings, state)
        kind = self.p.stream_map[step.stream]
        values, key = self._inputs(step, bindings, state, kind)
        if isinstance(kind, Generator):
            return self._after(self._draw(step, kind, values, key, int(choice), state, bindings, rng),
                               state, kind, step)
        if isinstance(kind, ListFn):
            got = self._memo[key]
            item = got.item(choice)
            if kind.map is None:
                return self._after(self._bound(step, item, values, deterministic=True), state, kind,
                                   step)
            try:
                out = self._user(step.stream, kind.map, *values, item)
            except Exception as exc:  # noqa: BLE001
                return self._fail(step, values, *_why(exc))
            return self._after(self._bound(step, out, values, deterministic=True), state, kind, step)
        if isinstance(kind, Sampler):
            try:
                out = self._call(step.stream, kind, values + (choice,), state, bindings, rng)
            except Exception as exc:  # noqa: BLE001
                return self._fail(step, values, *_why(exc))
            return self._after(self._bound(step, out, values), state, kind, step)
        got = self._memo.get(key, _MISSING) if kind.memo else _MISSING
        if got is _MISSING:
            try:
                got = self._call(step.stream, kind, values, state, bindings, rng)
            except StreamTimeout as exc:      # not memoised: the budget, not the inputs, ended it
                return self._fail(step, values, "timeout", str(exc))
            except Exception as exc:  # noqa: BLE001
                got = _Error(f"{type(exc).__name__}: {exc}")
            if kind.memo:
                self._memo[key] = got
        fixed = not repeats(kind)
        if isinstance(got, _Error):
            return self._fail(step, values, "error", got.text, fixed)
        if isinstance(kind, Test):
            if isinstance(got, Failed):
                return self._fail(step, values, got.reason, got.detail, fixed, got.culprits)
            if bool(got) != step.negated:
                return self._after(Outcome(True, deterministic=fixed), state, kind, step)
            return self._fail(step, values, "true" if step.negated else "false", "", fixed)
        return self._after(self._bound(step, got, values, deterministic=fixed), state, kind, step)

    # -- the world, when there is one ------------------------------------------------------
    def enter(self, state) -> None:
        """Put the world at a node's state (for a policy that looks at it)."""
        self._restore(state)

    def _restore(self, state) -> None:
        if self.world is not None and state[1] != self._at:
            self.world.restore(state[1])
            self._at = state[1]

    def _after(self, out: Outcome, state, kind, step: StreamStep) -> Outcome:
        """A successful stream's outcome with its motion cost and the world as it left it."""
        if not out.ok:
            return out
        cost = 0.0
        if kind.cost is not None and out.outputs:
            try:
                cost = float(self._user(step.stream, kind.cost, *out.outputs.values()))
            except Exception as exc:  # noqa: BLE001 - a broken cost= fails the step, not the search
                reason, detail = _why(exc)
                return self._fail(step, (), reason, "cost=: " + detail, reason != "timeout")
        new_state = (state[0], self._save()) if self.world is not None else None
        if cost or new_state is not None:
            return Outcome(True, out.outputs, new_state, cost, deterministic=out.deterministic)
        return out

    # -- streams --------------------------------------------------------------------------
    def _inputs(self, step: StreamStep, bindings, state, kind) -> tuple[tuple, tuple]:
        values = tuple(bindings[n] if is_placeholder(n) else self.table.value(n) for n in step.inputs)
        if not (kind.memo or isinstance(kind, (Generator, ListFn))):
            return values, None       # never looked up: no names to make, no values kept alive
        key = (step.stream,) + tuple(map(self.table.name, values))
        if kind.fluents:
            key += (self._fluent_key(step, state, bindings),)
        return values, key

    def _fluent_key(self, step, state, bindings) -> frozenset:
        return frozenset(tuple(self.table.name(v) for v in f) for f in self._fluents(step, state, bindings))

    def _fluents(self, step: StreamStep, state, bindings) -> list[tuple]:
        wanted = set(self.p.streams.stream(step.stream).fluents)
        out = []
        for f in sorted(state[0] if self.world is not None else state):
            if f[0] in wanted:
                out.append((f[0],) + tuple(bindings[a] if is_placeholder(a) else self.table.value(a)
                                           for a in f[1:]))
        return out

    def _call(self, name: str, kind, values: tuple, state, bindings, rng):
        self.calls[name] = self.calls.get(name, 0) + 1
        kw = {}
        if kind.fluents:
            kw["fluents"] = self._fluents(StreamStep(name, (), ()), state, bindings)
        if kind.rng:
            kw["rng"] = rng
        g = self._generators
        if g is not None and g.watching():
            return g.call(name, self.budget.call, kind.fn, *values, **kw)
        # The hot path: Budget.call inline, so a stream's callable runs one frame below this.
        b = self.budget
        b.refuse_if_over()
        try:
            b.in_call += 1
            try:
                return kind.fn(*values, **kw)
            finally:
                b.in_call -= 1
        except Overrun as exc:
            raise b.interrupted(exc) from None

    def _user(self, name: str, fn, *args, **kwargs):
        """A call of user code, kept to the budget (StreamTimeout) and watched while solves overlap."""
        g = self._generators
        if g is not None and g.watching():
            return g.call(name, self.budget.call, fn, *args, **kwargs)
        return self.budget.call(fn, *args, **kwargs)

    def _draw(self, step, kind, values, key, index: int, state, bindings, rng) -> Outcome:
        draws = self._memo.get(key)
        if draws is None:
            try:
                draws = _Draws(iter(self._call(step.stream, kind, values, state, bindings, rng)))
            except StreamTimeout as exc:
                return self._fail(step, values, "timeout", str(exc))
            except Exception as exc:  # noqa: BLE001
                draws = _Draws(iter(()))
                draws.done, draws.failure = True, _why(exc)
            self._memo[key] = draws
        while len(draws.got) <= index and not draws.done:
            try:
                item = self._user(step.stream, next, draws.it)
            except StopIteration:
                draws.done = True
                break
            except StreamTimeout as exc:
                if not exc.interrupted:   # never entered: the generator is as it was
                    return self._fail(step, values, "timeout", str(exc))
                draws.done, draws.failure = True, ("timeout", str(exc))
                break
            except Exception as exc:  # noqa: BLE001 - a generator that raised (or was stopped) is finished
                draws.done, draws.failure = True, _why(exc)
                break
            if isinstance(item, list):
                draws.got.extend([self._snapshot(x) for x in item] if item else [None])
            else:
                draws.got.append(self._snapshot(item))
        if index >= len(draws.got):
            reason, detail = draws.failure or ("exhausted", "")
            return Outcome(False, failure=Failure(step.stream, reason, tuple(step.inputs), detail),
                           deterministic=True, exhausted=True)
        out = self._bound(step, draws.got[index], values)
        if draws.done and index == len(draws.got) - 1:
            # The last draw of a generator known to have stopped (the same inputs drawn out
            # at another node): the node asks for no later one, which could only fail.
            out = replace(out, exhausted=True)
        return out


class _Choices:
    """A list function's answer: its items, and the choices shown to the policy (the items
    themselves when they are single hashable values, else their indices)."""

    __slots__ = ("items", "shown", "_index")

    def __init__(self, items: list, mapped: bool) -> None:
        self.items = items
        plain = [it if mapped else (it[0] if len(it) == 1 else it) for it in items]
        try:
            index = {v: i for i, v in enumerate(plain)}
            ok = len(index) == len(plain)
        except TypeError:
            ok = False
        if ok:
            self.shown, self._index = tuple(plain), index
        else:
            self.shown, self._index = tuple(range(len(items))), None

    def item(self, choice):
        return self.items[self._index[choice] if self._index is not None else int(choice)]


class _Error:
    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


_MISSING = object()
