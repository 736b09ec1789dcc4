"""The parsed language: domains, problems and stream files as plain frozen data."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union


@dataclass(frozen=True)
class Param:
    name: str              # "?x" for a variable, a plain name for an object or constant
    type: str = "object"


@dataclass(frozen=True)
class Atom:
    predicate: str         # "=" for equality
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"({' '.join((self.predicate,) + self.args)})"


@dataclass(frozen=True)
class Not:
    arg: "Formula"


@dataclass(frozen=True)
class And:
    parts: tuple["Formula", ...]


@dataclass(frozen=True)
class Or:
    parts: tuple["Formula", ...]


@dataclass(frozen=True)
class Imply:
    condition: "Formula"
    consequence: "Formula"


@dataclass(frozen=True)
class Exists:
    params: tuple[Param, ...]
    body: "Formula"


@dataclass(frozen=True)
class Forall:
    params: tuple[Param, ...]
    body: "Formula"


Formula = Union[Atom, Not, And, Or, Imply, Exists, Forall]
TRUE = And(())


@dataclass(frozen=True)
class FuncTerm:
    """A numeric function application such as `(Dist ?q1 ?q2)` or `(total-cost)`."""

    name: str
    args: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"({' '.join((self.name,) + self.args)})"


@dataclass(frozen=True)
class Literal:
    atom: Atom
    positive: bool = True


@dataclass(frozen=True)
class When:
    condition: Formula
    effects: tuple["Effect", ...]


@dataclass(frozen=True)
class ForallEffect:
    params: tuple[Param, ...]
    effects: tuple["Effect", ...]


@dataclass(frozen=True)
class Increase:
    target: FuncTerm                    # (total-cost) for action costs
    amount: Union[float, FuncTerm]


Effect = Union[Literal, When, ForallEffect, Increase]


@dataclass(frozen=True)
class Action:
    name: str
    params: tuple[Param, ...]
    precondition: Formula
    effects: tuple[Effect, ...]


@dataclass(frozen=True)
class Axiom:
    """A `:derived` predicate: `head` holds whenever `body` does."""

    head: Atom
    params: tuple[Param, ...]
    body: Formula


@dataclass(frozen=True)
class Domain:
    name: str
    requirements: tuple[str, ...]
    types: dict[str, str]                 # type -> parent type
    constants: tuple[Param, ...]
    predicates: dict[str, tuple[Param, ...]]
    functions: dict[str, tuple[Param, ...]]
    actions: tuple[Action, ...]
    axioms: tuple[Axiom, ...]
    file: str = "<domain>"
    warnings: tuple[str, ...] = field(default=(), compare=False)

    def action(self, name: str) -> Action:
        for a in self.actions:
            if a.name == name:
                return a
        raise KeyError(name)


@dataclass(frozen=True)
class Problem:
    name: str
    domain_name: str
    objects: tuple[Param, ...]
    init: tuple[Atom, ...]
    numeric_init: tuple[tuple[FuncTerm, float], ...]
    goal: Formula
    metric: tuple[str, FuncTerm] | None = None     # ("minimize", (total-cost))
    file: str = "<problem>"


@dataclass(frozen=True)
class Stream:
    """`(:stream NAME :inputs ... :domain ... :outputs ... :certified ... [:fluents ...])`."""

    name: str
    inputs: tuple[str, ...]
    domain: tuple[Atom, ...]
    outputs: tuple[str, ...]
    certified: tuple[Atom, ...]
    fluents: tuple[str, ...] = ()

    @property
    def is_test(self) -> bool:
        return not self.outputs


@dataclass(frozen=True)
class StreamFunction:
    """`(:function (Dist ?q1 ?q2) (and ...))`: a numeric value computed by the stream map."""

    head: FuncTerm
    domain: tuple[Atom, ...]


@dataclass(frozen=True)
class StreamPredicate:
    """`(:predicate (Unsafe ?t ?o ?p) (and ...))`: a test evaluated lazily, optimistically false."""

    head: Atom
    domain: tuple[Atom, ...]


@dataclass(frozen=True)
class Rule:
    """`(:rule :inputs ... :domain ... :certified ...)`: facts implied without computation."""

    inputs: tuple[str, ...]
    domain: tuple[Atom, ...]
    certified: tuple[Atom, ...]


@dataclass(frozen=True)
class StreamFile:
    name: str
    streams: tuple[Stream, ...]
    functions: tuple[StreamFunction, ...] = ()
    predicates: tuple[StreamPredicate, ...] = ()
    rules: tuple[Rule, ...] = ()
    file: str = "<stream>"
    warnings: tuple[str, ...] = field(default=(), compare=False)

    def predicate_arities(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for s in self.streams:
            for a in s.domain + s.certified:
                out.setdefault(a.predicate, len(a.args))
        for r in self.rules:
            for a in r.domain + r.certified:
                out.setdefault(a.predicate, len(a.args))
        for p in self.predicates:
            out.setdefault(p.head.predicate, len(p.head.args))
        return out

    def stream(self, name: str) -> Stream:
        for s in self.streams:
            if s.name == name:
                return s
        raise KeyError(name)


def subformulas(f: Formula):
    """`f` and every formula inside it, outermost first."""
    yield f
    if isinstance(f, Not):
        yield from subformulas(f.arg)
    elif isinstance(f, (And, Or)):
        for p in f.parts:
            yield from subformulas(p)
    elif isinstance(f, Imply):
        yield from subformulas(f.condition)
        yield from subformulas(f.consequence)
    elif isinstance(f, (Exists, Forall)):
        yield from subformulas(f.body)


def subeffects(effects: tuple[Effect, ...]):
    """Every effect, nested ones (inside `when` and `forall`) included."""
    for e in effects:
        yield e
        if isinstance(e, (When, ForallEffect)):
            yield from subeffects(e.effects)


def action_formulas(action: Action):
    """Every formula of an action: its precondition and the conditions of its `when`s."""
    yield from subformulas(action.precondition)
    for e in subeffects(action.effects):
        if isinstance(e, When):
            yield from subformulas(e.condition)
