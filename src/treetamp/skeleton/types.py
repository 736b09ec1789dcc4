"""The data a skeleton hands to the search: ground actions over placeholders and the operator plan."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property


def is_placeholder(name: str) -> bool:
    """Placeholders (optimistic objects) are written `#name`; real objects never start with `#`."""
    return name.startswith("#")


@dataclass(frozen=True)
class StreamStep:
    """One optimistic stream instance: run `stream` on `inputs`, bind `outputs` (placeholders).

    A test (a stream with no outputs, or a `:predicate` checked because a precondition
    needs it false) has `outputs == ()`; `negated` is True for the latter.
    """

    stream: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    certified: tuple[tuple[str, ...], ...] = ()
    negated: bool = False

    @property
    def name(self) -> str:
        return self.stream

    def __str__(self) -> str:
        out = f" -> ({' '.join(self.outputs)})" if self.outputs else ""
        neg = "not " if self.negated else ""
        return f"{neg}{self.stream}({' '.join(self.inputs)}){out}"


@dataclass(frozen=True)
class ActionStep:
    """One ground action of the skeleton; arguments may be placeholders."""

    action: str
    args: tuple[str, ...]

    @property
    def name(self) -> str:
        return self.action

    def __str__(self) -> str:
        return f"({self.action} {' '.join(self.args)})"


Step = StreamStep | ActionStep


@dataclass(frozen=True)
class Skeleton:
    """A candidate plan over placeholders, with the streams that bind them.

    `operators` interleaves stream steps and the actions in order: each stream sits right
    before the first action (or stream) that needs one of its outputs.
    """

    actions: tuple[ActionStep, ...]
    operators: tuple[Step, ...]
    cost: float = 0.0
    index: int = field(default=0, compare=False)

    @cached_property
    def acted_on(self) -> frozenset[str]:
        """The real objects (not placeholders) its actions take as arguments."""
        return frozenset(a for step in self.actions for a in step.args if not is_placeholder(a))

    def placeholders(self) -> tuple[str, ...]:
        seen: dict[str, None] = {}
        for step in self.operators:
            names = step.inputs + step.outputs if isinstance(step, StreamStep) else step.args
            for n in names:
                if is_placeholder(n):
                    seen.setdefault(n)
        return tuple(seen)
