"""The StepRunner of any stream map: streams call their Python callables, actions update facts.

The world state of a node is its set of fluent facts (predicates some action changes), over
the skeleton's names; a stream with `:fluents` receives them with the node's values bound.
Calls on the same inputs are made once (a function's result, a test's verdict, a list) or
drawn once (a generator's i-th value), as PDDLStream does, so the tree may revisit inputs
for free. Nothing here knows a simulator.
"""
from __future__ import annotations

from typing import Any, Mapping

from treetamp.engine.kinds import Function, Generator, ListFn, Sampler, Test, as_outputs
from treetamp.engine.problem import Problem
from treetamp.lang.ast import ForallEffect, FuncTerm, Increase, Literal, When
from treetamp.lang.semantics import FactIndex, Objects, fact, successor
from treetamp.search.interfaces import Decision, Failure, Outcome
from treetamp.skeleton.types import ActionStep, Step, StreamStep, is_placeholder

_DRAW = Decision("continuous", dim=0)
_LIST = Decision("discrete", dynamic=True)


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


class _Draws:
    """One generator on one input: what it gave so far, in order."""

    __slots__ = ("it", "got", "done", "error")

    def __init__(self, it) -> None:
        self.it, self.got, self.done, self.error = it, [], False, ""


class StreamMapRunner:
    def __init__(self, problem: Problem) -> None:
        self.p = problem
        self.table = problem.table
        dom = problem.domain
        self.fluent_predicates = {e.atom.predicate for a in dom.actions for e in _literals(a.effects)}
        init = [fact(a) for a in problem.pddl.init]
        self._root = frozenset(f for f in init if f[0] in self.fluent_predicates)
        self._static = FactIndex(f for f in init if f[0] not in self.fluent_predicates)
        # Objects some action could change a fact of: the only ones a failure can blame.
        self.movable = frozenset(a for f in self._root for a in f[1:])
        self._actions = {a.name: a for a in dom.actions}
        self._plain = {a.name: all(isinstance(e, (Literal, Increase)) for e in a.effects)
                       for a in dom.actions}
        self._objects = None
        self._memo: dict[tuple, Any] = {}       # (stream, input names) -> result
        self.calls: dict[str, int] = {}          # stream -> calls of its callable

    # -- the StepRunner contract ----------------------------------------------------------
    def root_state(self) -> frozenset:
        return self._root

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

    def choices(self, step: StreamStep, bindings: Mapping[str, Any], state: frozenset):
        kind = self.p.stream_map[step.stream]
        values, key = self._inputs(step, bindings, state, kind)
        got = self._memo.get(key)
        if got is None:
            try:
                raw = self._call(step.stream, kind, values, state, bindings)
                got = [] if raw is None else [as_outputs(o, len(step.outputs)) for o in raw]
                if any(o is None for o in got):
                    got = Failure(step.stream, "bad-output", self._describe(values),
                                  f"a list function returns a list of {len(step.outputs)}-tuples")
            except Exception as exc:  # noqa: BLE001 - a crash is this call's failure
                got = Failure(step.stream, "error", self._describe(values), f"{type(exc).__name__}: {exc}")
            self._memo[key] = got
        if isinstance(got, Failure):
            return got
        if not got:
            return Failure(step.stream, "empty", self._describe(values), "the list function returned no choice")
        return tuple(range(len(got)))

    def run(self, step: Step, bindings: Mapping[str, Any], choice: Any, state: frozenset,
            rng) -> Outcome:
        if isinstance(step, ActionStep):
            return self._action(step, bindings, state)
        kind = self.p.stream_map[step.stream]
        values, key = self._inputs(step, bindings, state, kind)
        if isinstance(kind, Generator):
            return self._draw(step, kind, values, key, int(choice), state, bindings)
        if isinstance(kind, ListFn):
            got = self._memo[key]
            return self._bound(step, got[int(choice)], values, deterministic=True)
        if isinstance(kind, Sampler):
            try:
                out = self._call(step.stream, kind, values + (choice,), state, bindings)
            except Exception as exc:  # noqa: BLE001
                return self._fail(step, values, "error", f"{type(exc).__name__}: {exc}")
            return self._bound(step, as_outputs(out, len(step.outputs)), values)
        got = self._memo.get(key, _MISSING)
        if got is _MISSING:
            try:
                got = self._call(step.stream, kind, values, state, bindings)
            except Exception as exc:  # noqa: BLE001
                got = _Error(f"{type(exc).__name__}: {exc}")
            self._memo[key] = got
        if isinstance(got, _Error):
            return self._fail(step, values, "error", got.text)
        if isinstance(kind, Test):
            ok = bool(got) != step.negated
            if ok:
                return Outcome(True, deterministic=True)
            return self._fail(step, values, "true" if step.negated else "false", "")
        return self._bound(step, as_outputs(got, len(step.outputs)), values, deterministic=True)

    # -- streams --------------------------------------------------------------------------
    def _inputs(self, step: StreamStep, bindings, state, kind) -> tuple[tuple, tuple]:
        values = tuple(bindings[n] if is_placeholder(n) else self.table.value(n) for n in step.inputs)
        key = (step.stream,) + tuple(map(self.table.name, values))
        if getattr(kind, "fluents", False):
            key += (self._fluent_key(step, state, bindings),)
        return values, key

    def _fluent_key(self, step, state, bindings) -> frozenset:
        return frozenset(tuple(self.table.name(v) for v in f) for f in self._fluents(step, state, bindings))

    def _fluents(self, step: StreamStep, state, bindings) -> list[tuple]:
        wanted = set(self.p.streams.stream(step.stream).fluents)
        out = []
        for f in sorted(state):
            if f[0] in wanted:
                out.append((f[0],) + tuple(bindings[a] if is_placeholder(a) else self.table.value(a)
                                           for a in f[1:]))
        return out

    def _call(self, name: str, kind, values: tuple, state, bindings):
        self.calls[name] = self.calls.get(name, 0) + 1
        if getattr(kind, "fluents", False):
            step = StreamStep(name, (), ())
            return kind.fn(*values, fluents=self._fluents(step, state, bindings))
        return kind.fn(*values)

    def _draw(self, step, kind, values, key, index: int, state, bindings) -> Outcome:
        draws = self._memo.get(key)
        if draws is None:
            try:
                draws = _Draws(iter(self._call(step.stream, kind, values, state, bindings)))
            except Exception as exc:  # noqa: BLE001
                draws = _Draws(iter(()))
                draws.done, draws.error = True, f"{type(exc).__name__}: {exc}"
            self._memo[key] = draws
        while len(draws.got) <= index and not draws.done:
            try:
                item = next(draws.it)
            except StopIteration:
                draws.done = True
                break
            except Exception as exc:  # noqa: BLE001 - a generator that raised is finished
                draws.done, draws.error = True, f"{type(exc).__name__}: {exc}"
                break
            if isinstance(item, list):
                draws.got.extend(item if item else [None])
            else:
                draws.got.append(item)
        if index >= len(draws.got):
            reason, detail = ("error", draws.error) if draws.error else ("exhausted", "")
            return Outcome(False, failure=Failure(step.stream, reason, self._describe(values), detail),
                           deterministic=True, exhausted=True)
        return self._bound(step, as_outputs(draws.got[index], len(step.outputs)), values)

    def _bound(self, step: StreamStep, outs: tuple | None, values, deterministic: bool = False) -> Outcome:
        if outs is None:
            return self._fail(step, values, "none", "", deterministic)
        return Outcome(True, dict(zip(step.outputs, outs)), deterministic=deterministic)

    def _fail(self, step, values, reason: str, detail: str, deterministic: bool = True) -> Outcome:
        return Outcome(False, failure=Failure(step.name, reason, self._describe(values), detail),
                       deterministic=deterministic)

    @staticmethod
    def _describe(values) -> tuple[str, ...]:
        return tuple(_short(v) for v in values)

    # -- actions --------------------------------------------------------------------------
    def _action(self, step: ActionStep, bindings, state: frozenset) -> Outcome:
        act = self._actions[step.action]
        subst = dict(zip((p.name for p in act.params), step.args))
        try:
            cost = sum(self._cost(e.amount, subst, bindings) for e in act.effects
                       if isinstance(e, Increase) and e.target.name == "total-cost")
        except _CostError as exc:
            return Outcome(False, failure=Failure(step.action, "cost", tuple(step.args), str(exc)),
                           deterministic=True)
        if self._plain[step.action]:
            adds = {fact(e.atom, subst) for e in act.effects if isinstance(e, Literal) and e.positive}
            dels = {fact(e.atom, subst) for e in act.effects if isinstance(e, Literal) and not e.positive}
            new = (state - dels) | adds
        else:
            both = FactIndex(set(state) | self._static.all())
            after = successor(self.p.domain, step.action, step.args, both, self._objects_all())
            new = frozenset(f for f in after.all() if f[0] in self.fluent_predicates)
        return Outcome(True, state=frozenset(new), motion_cost=cost, deterministic=True)

    def action_cost(self, step: ActionStep, bindings) -> float:
        act = self._actions[step.action]
        subst = dict(zip((p.name for p in act.params), step.args))
        return sum(self._cost(e.amount, subst, bindings) for e in act.effects
                   if isinstance(e, Increase) and e.target.name == "total-cost")

    def _cost(self, amount, subst, bindings) -> float:
        if not isinstance(amount, FuncTerm):
            return float(amount)
        if not amount.args:
            if amount.name in self.p.constant_values:
                return self.p.constant_values[amount.name]
        names = tuple(subst.get(a, a) for a in amount.args)
        values = tuple(bindings[n] if is_placeholder(n) else self.table.value(n) for n in names)
        key = ("#cost", amount.name) + tuple(map(self.table.name, values))
        got = self._memo.get(key)
        if got is None:
            fn = self.p.costs.get(amount.name)
            if fn is None:
                raise _CostError(f"no value for ({amount.name}{''.join(' ' + n for n in names)})")
            try:
                got = float(fn(*values))
            except Exception as exc:  # noqa: BLE001
                raise _CostError(f"{amount.name}: {type(exc).__name__}: {exc}") from None
            self._memo[key] = got
        return got

    def _objects_all(self) -> Objects:
        if self._objects is None:
            self._objects = Objects(self.p.domain.constants + self.p.pddl.objects, self.p.domain.types)
        return self._objects


class _Error:
    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


class _CostError(Exception):
    pass


_MISSING = object()


def _literals(effects):
    for e in effects:
        if isinstance(e, Literal):
            yield e
        elif isinstance(e, (When, ForallEffect)):
            yield from _literals(e.effects)
