"""What the search needs from the world, and what it hands back: its only contract with the rest.

The search never touches the simulator or a stream's code. A `StepRunner` runs each step of an
operator plan for it: the engine's StreamMapRunner (engine/runner.py) for any problem, the
robot's included (its World restored before every step), or a hand-written one in the tests.
The runner is where a stream's failure (its `Failed`, or an exception) becomes a `Failure`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Mapping, Protocol, Sequence

import numpy as np

from treetamp.skeleton.types import Step

DecisionKind = Literal["discrete", "continuous"]


@dataclass(frozen=True)
class Decision:
    """A free choice inside a step: one of `choices`, or a seed in [0, 1]^dim.

    Two forms come from streams whose values only the stream can make:
    - continuous with `dim == 0`: a generator. The policy is not asked; the i-th child of the
      node is the stream's i-th draw (the choice passed to the runner is i).
    - discrete with `dynamic=True`: a list function. The choices depend on the bound inputs,
      so each node asks `runner.choices(...)` once, before its first child.
    """

    kind: DecisionKind
    choices: tuple[Any, ...] = ()
    dim: int = 0
    dynamic: bool = False

    @property
    def draws(self) -> bool:
        return self.kind == "continuous" and self.dim == 0


@dataclass(frozen=True)
class Failure:
    """Why a step failed: the stream or action, its bound inputs, a reason code, detail text."""

    step: str
    reason: str
    inputs: tuple[str, ...] = ()
    detail: str = ""
    culprits: tuple[str, ...] = ()        # objects the step found in its way


@dataclass(frozen=True)
class Outcome:
    """The result of running one step on bound inputs.

    `outputs` maps the step's output placeholders to real values; `state` is an opaque
    token for the world state after the step (restored before running a child);
    `motion_cost` is the robot motion the step added (base path + arm joint path).
    `deterministic` (added for the search): True when re-running the step on the same inputs
    and state would give the same outcome (a fixed grasp pose, a collision test); a transition
    made only of such steps is never retried. The default, False, allows retries.
    """

    ok: bool
    outputs: Mapping[str, Any] = field(default_factory=dict)
    state: Any = None
    motion_cost: float = 0.0
    failure: Failure | None = None
    deterministic: bool = False
    # A draw at a decision that can give nothing more (a generator that stopped): the node
    # makes no more children. On a failed draw, or on a successful one known to be the last.
    exhausted: bool = False


class StepRunner(Protocol):
    """Runs steps for the search. A runner whose steps have `Decision(dynamic=True)` also has
    `choices(step, bindings, state)`: the tuple of that node's choices, or a Failure."""

    def root_state(self) -> Any:
        """World state token at the start of every branch."""

    def decision(self, step: Step) -> Decision | None:
        """The free choice of this step, or None if the step has none (a transition step)."""

    def run(self, step: Step, bindings: Mapping[str, Any], choice: Any, state: Any,
            rng: np.random.Generator) -> Outcome:
        """Restore `state`, run `step` with its inputs resolved through `bindings`.

        `choice` is the policy's value for a decision step, None otherwise. Must not raise:
        an exception inside a stream is reported as a failed Outcome.
        """


class Policy(Protocol):
    """Proposes the next value at a decision node."""

    name: str

    def propose(self, step: Step, decision: Decision, bindings: Mapping[str, Any],
                tried: Sequence[Any], rng: np.random.Generator) -> Any:
        """A discrete choice not in `tried` (None when all are tried), or a continuous seed.

        Returning None declines. A continuous node then makes no more children; a discrete
        node with untried choices is deferred: once all its children are dead, the search asks
        `fallback(step, decision, bindings, tried, rng)` if the policy has it (it must return an
        untried choice), else takes the first untried choice in `decision.choices` order.

        A policy with a `look_ahead(steps)` method is told, before each call, the steps its
        branch runs after this one (a grasp chosen now is the grasp a later step sets the
        box down with).
        """
