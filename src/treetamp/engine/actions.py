"""The action steps of StreamMapRunner: an action's effects on the node's fluent facts, its
cost (constants, or the problem's cost functions called once per argument tuple), and the
world update a problem's `actions` map gives it. A mixin: it reads the runner's problem
(`p`), tables, memo, `_user` and `_why`, and nothing here imports a simulator."""
from __future__ import annotations

from treetamp.engine.budget import StreamTimeout
from treetamp.engine.kinds import Failed
from treetamp.lang.ast import ForallEffect, FuncTerm, Increase, Literal
from treetamp.lang.semantics import FactIndex, Objects, fact, is_forall_delete, successor
from treetamp.search.interfaces import Failure, Outcome
from treetamp.skeleton.types import ActionStep, is_placeholder


class ActionSteps:
    def _action(self, step: ActionStep, bindings, state: frozenset) -> Outcome:
        act = self._actions[step.action]
        subst = dict(zip((p.name for p in act.params), step.args))
        try:
            cost = self.action_cost(step, bindings)
        except _CostError as exc:
            return Outcome(False, failure=Failure(step.action, exc.reason, tuple(step.args), str(exc)),
                           deterministic=exc.reason != "timeout")
        facts = state[0] if self.world is not None else state
        if self._plain[step.action]:
            adds = {fact(e.atom, subst) for e in act.effects if isinstance(e, Literal) and e.positive}
            dels = {fact(e.atom, subst) for e in act.effects if isinstance(e, Literal) and not e.positive}
            for e in act.effects:
                if isinstance(e, ForallEffect):
                    dels |= _matching(e, subst, facts)
            new = frozenset((facts - dels) | adds)
        else:
            both = FactIndex(set(facts) | self._static.all())
            after = successor(self.p.domain, step.action, step.args, both, self._objects_all())
            new = frozenset(f for f in after.all() if f[0] in self.fluent_predicates)
        motion = cost if self._action_motion else 0.0
        if self.world is None:
            return Outcome(True, state=new, motion_cost=motion, deterministic=True)
        apply = self.world_actions.get(step.action)
        if apply is not None:
            args = [bindings[a] if is_placeholder(a) else self.table.value(a) for a in step.args]
            try:
                got = self._user(step.action, apply, *args)
            except Exception as exc:  # noqa: BLE001 - a broken world update fails this step
                got = Failed(*self._why(exc))
            if isinstance(got, Failed):
                return Outcome(False, failure=Failure(step.action, got.reason, tuple(step.args), got.detail,
                                                      tuple(got.culprits)))
        return Outcome(True, state=(new, self._save()), motion_cost=motion)

    def _save(self):
        # Not marked as where the world stands: the step's code ran just before, and a
        # world's save() need not capture what that code moved for scratch.
        self._at = None
        return self.world.save()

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
                got = float(self._user(amount.name, fn, *values))
            except StreamTimeout as exc:
                raise _CostError(f"{amount.name}: {exc}", "timeout") from None
            except Exception as exc:  # noqa: BLE001
                raise _CostError(f"{amount.name}: {type(exc).__name__}: {exc}") from None
            self._memo[key] = got
        return got

    def _objects_all(self) -> Objects:
        if self._objects is None:
            self._objects = Objects(self.p.domain.constants + self.p.pddl.objects, self.p.domain.types)
        return self._objects


class _CostError(Exception):
    def __init__(self, text: str, reason: str = "cost") -> None:
        super().__init__(text)
        self.reason = reason


def fluent_forall_delete(e, fluents) -> bool:
    return isinstance(e, ForallEffect) and is_forall_delete(e) and all(
        x.atom.predicate in fluents for x in e.effects)


def _matching(e: ForallEffect, subst, facts) -> set:
    """The facts a universal delete removes: those its literals' patterns match (on a plain
    set: lang.semantics matches a FactIndex, this is the hot path of plain actions)."""
    out = set()
    bound = {p.name for p in e.params}
    for lit in e.effects:
        pattern = tuple(None if a in bound else subst.get(a, a) for a in lit.atom.args)
        for f in facts:
            if f[0] == lit.atom.predicate and all(v is None or v == x for v, x in zip(pattern, f[1:])):
                out.add(f)
    return out
