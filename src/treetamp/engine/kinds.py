"""Stream kinds: how a Python callable behind a stream name becomes a node of the tree.

| kind       | the callable                          | in the tree                              |
|------------|---------------------------------------|------------------------------------------|
| Generator  | `fn(*inputs)` -> iterable of outputs   | continuous decision, i-th child = i-th draw |
| Sampler    | `fn(*inputs, seed)` -> outputs or None | continuous decision, the policy picks seed |
| ListFn     | `fn(*inputs)` -> list of outputs       | discrete decision over the list           |
| Function   | `fn(*inputs)` -> outputs or None       | transition step (called once per inputs)  |
| Test       | `fn(*inputs)` -> bool                  | transition step without outputs           |
| Cost       | `fn(*inputs)` -> number                | a `:function` value, once its inputs bind |

"outputs" is a tuple with one value per declared output, checked on every call (a wrong
count is that stream's failure "arity"); a stream with one output may return the bare
value unless the value is itself a tuple (a tuple is always read as the outputs). A
generator may yield a list of output tuples (several draws at once) or None/[] (nothing
this time: that child fails, the next may not). A plain callable
in a stream map is wrapped by `as_kind`: a test when the stream has no outputs, a
generator when it is a generator function, else a function.
"""
from __future__ import annotations

import inspect
from dataclasses import KW_ONLY, dataclass, field
from typing import Any, Callable


# Options every kind takes:
#   fluents  receives `fluents=[...]` (set from the stream's :fluents)
#   rng      receives `rng=` (a numpy Generator drawn from the solve's seed)
#   memo     one call per inputs (PDDLStream's rule); False for callables that read a world
#            the inputs do not describe (a simulator whose state the actions change)
#   cost     outputs -> motion cost added to the node (eq. 2's motionCost), e.g. a path length
#   deterministic  the same inputs and world give the same answer, so a transition made of
#            such steps is never retried; None: the same as memo


@dataclass(frozen=True)
class _Kind:
    fn: Callable[..., Any]
    _: KW_ONLY
    fluents: bool = False
    rng: bool = False
    memo: bool = True
    cost: Callable[..., float] | None = None
    deterministic: bool | None = None


@dataclass(frozen=True)
class Generator(_Kind):
    pass


@dataclass(frozen=True)
class Sampler(_Kind):
    dim: int = 1
    memo: bool = field(default=False, kw_only=True)     # a seed is new each time

    def __post_init__(self) -> None:
        if self.dim < 1:
            raise ValueError("Sampler.dim must be >= 1 (the seed is a point of [0, 1]^dim)")


@dataclass(frozen=True)
class ListFn(_Kind):
    """A discrete decision over `fn(*inputs)`'s list. With `map`, the list holds choices and
    `map(*inputs, choice)` computes the outputs (or a Failed): the discrete twin of Sampler.
    Choices that are single hashable values (enums, strings, ints) are shown to the policy as
    those values, others as their indices."""

    map: Callable[..., Any] | None = None


@dataclass(frozen=True)
class Function(_Kind):
    pass


@dataclass(frozen=True)
class Test(_Kind):
    pass


@dataclass(frozen=True)
class Cost:
    fn: Callable[..., Any]


@dataclass(frozen=True)
class Failed:
    """What a stream callable may return instead of None to say why it failed."""

    reason: str
    detail: str = ""
    # Objects in the way (names as the problem's objects): the search blames them as it
    # blames a failed step's inputs, so skeletons that act on them open first.
    culprits: tuple[str, ...] = ()


def repeats(kind) -> bool:
    """Whether a call of `kind` may be retried for another answer (see `deterministic`)."""
    return not (kind.memo if kind.deterministic is None else kind.deterministic)


Kind = Generator | Sampler | ListFn | Function | Test
KINDS = (Generator, Sampler, ListFn, Function, Test)


def as_kind(value: Any, has_outputs: bool) -> Kind:
    """The kind of a stream map entry (a wrapped kind, or a plain callable to classify)."""
    if isinstance(value, KINDS):
        return value
    if isinstance(value, Cost):
        raise TypeError("a Cost belongs to a (:function ...), not a (:stream ...)")
    if not callable(value):
        raise TypeError(f"expected a callable or a stream kind, got {type(value).__name__}")
    if not has_outputs:
        return Test(value)
    if inspect.isgeneratorfunction(value):
        return Generator(value)
    return Function(value)


class OutputArity(ValueError):
    """A stream's answer that is not one value per declared output."""

    def __init__(self, got: str, n: int, tuple_for_one: bool = False) -> None:
        super().__init__(f"returned {got} for {n} output(s)")
        self.got, self.n, self.tuple_for_one = got, n, tuple_for_one

    def message(self, stream: str, outputs: tuple[str, ...]) -> str:
        text = (f"stream {stream!r} returned {self.got} for its {self.n} output"
                f"{'' if self.n == 1 else 's'} ({' '.join(outputs)})")
        if self.tuple_for_one:
            text += ": a tuple is read as the tuple of outputs, so return (value,)"
        return text


def as_outputs(value: Any, n: int) -> tuple | None:
    """One answer as an output tuple of length n; None for None; OutputArity otherwise.

    As in PDDLStream a tuple is always the tuple of outputs (a one-output stream returning a
    3-tuple is wrong, not a tuple-valued output); a one-output stream may also return its
    value bare when that value is not a tuple (a list, an array, a dict, a number). A Failed,
    bare or as a 1-tuple, passes for any n."""
    if value is None:
        return None
    if isinstance(value, tuple):
        if len(value) == n or (len(value) == 1 and isinstance(value[0], Failed)):
            return value
        raise OutputArity(f"{len(value)} value{'' if len(value) == 1 else 's'}", n, n == 1)
    if isinstance(value, Failed) or n == 1:
        return (value,)
    if isinstance(value, list):
        if len(value) == n:
            return tuple(value)
        raise OutputArity(f"a list of {len(value)} value{'' if len(value) == 1 else 's'}", n)
    raise OutputArity(f"one {type(value).__name__}", n)
