"""From a success terminal to the plan: the actions with every argument bound."""
from __future__ import annotations

from typing import Any, Mapping, Sequence

from treetamp.search.nodes import Node
from treetamp.skeleton.types import ActionStep, is_placeholder

# An action and its argument values: a placeholder's value from the bindings, and a real
# object (not a placeholder, e.g. `box1`, `q0`) as its name string, as it stands in the skeleton.
PlanStep = tuple[ActionStep, tuple[Any, ...]]


def bind_args(args: Sequence[str], bindings: Mapping[str, Any]) -> tuple[Any, ...]:
    unbound = [a for a in args if is_placeholder(a) and a not in bindings]
    if unbound:
        raise KeyError(f"placeholders left unbound: {' '.join(unbound)}")
    return tuple(bindings[a] if is_placeholder(a) else a for a in args)


def extract_plan(terminal: Node) -> list[PlanStep]:
    """The actions of the terminal's skeleton in operator order, arguments resolved."""
    assert terminal.success and terminal.branch is not None
    ops = terminal.branch.skeleton.operators
    return [(op, bind_args(op.args, terminal.bindings)) for op in ops if isinstance(op, ActionStep)]


def best_success(successes: Sequence[Node]) -> Node | None:
    """The highest-value complete branch; the first found wins a tie."""
    best: Node | None = None
    for node in successes:
        if best is None or node.value > best.value:
            best = node
    return best


def mark_plan_path(terminal: Node) -> None:
    for node in terminal.path_from_root():
        node.on_plan = True
