"""Synthetic step runners for the search tests: no simulator, known answers.

(No tests here; the name only keeps it within the search test files.)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from treetamp.search.interfaces import Decision, Failure, Outcome
from treetamp.skeleton.types import ActionStep, Skeleton, Step, StreamStep

DIRECTIONS = ("+Z", "+X", "-X", "+Y", "-Y")

# rule(step, resolved inputs, choice, rng) -> (ok, outputs-by-position, motion cost, reason)
Rule = Callable[[Step, list, Any, np.random.Generator], tuple]


@dataclass
class FakeClock:
    now: float = 0.0
    tick: float = 0.0          # added on every read

    def __call__(self) -> float:
        t = self.now
        self.now += self.tick
        return t


@dataclass
class TableRunner:
    """A StepRunner driven by a table: step name -> Decision, step name -> rule."""

    decisions: dict[str, Decision]
    rules: dict[str, Rule] = field(default_factory=dict)
    clock: FakeClock | None = None
    run_cost_s: float = 0.0    # simulated seconds each run() takes on `clock`
    deterministic: frozenset[str] = frozenset()   # steps that report Outcome.deterministic
    calls: list[tuple[str, dict, Any]] = field(default_factory=list)

    def root_state(self) -> Any:
        return "s0"

    def decision(self, step: Step) -> Decision | None:
        return self.decisions.get(step.name)

    def run(self, step: Step, bindings: Mapping[str, Any], choice: Any, state: Any,
            rng: np.random.Generator) -> Outcome:
        if self.clock is not None:
            self.clock.now += self.run_cost_s
        self.calls.append((step.name, dict(bindings), choice))
        names = step.inputs if isinstance(step, StreamStep) else step.args
        inputs = [bindings.get(n, n) for n in names]
        rule = self.rules.get(step.name)
        ok, values, cost, reason = rule(step, inputs, choice, rng) if rule else (True, None, 0.0, "")
        det = step.name in self.deterministic
        if not ok:
            return Outcome(ok=False, motion_cost=cost, deterministic=det,
                           failure=Failure(step.name, reason, tuple(map(str, inputs))))
        outs = step.outputs if isinstance(step, StreamStep) else ()
        if values is None:
            values = [choice if choice is not None else f"{o}@{step.name}" for o in outs]
        return Outcome(ok=True, outputs=dict(zip(outs, values)), state=f"{state}/{step.name}",
                       motion_cost=cost, deterministic=det)


def ok(values: list | None = None, cost: float = 0.0) -> tuple:
    return True, values, cost, ""


def fail(reason: str, cost: float = 0.0) -> tuple:
    return False, None, cost, reason


# --- the pick problem (paper table II), with one working grasp direction -------------------

def pick_skeleton(obj: str = "box1", index: int = 0) -> Skeleton:
    ops: tuple[Step, ...] = (
        StreamStep("sample-grasp-direction", (obj,), ("#d0",)),
        StreamStep("sample-grasp", (obj, "#d0"), ("#g0",)),
        StreamStep("sample-base-position", (obj, "#d0", "#g0"), ("#q1",)),
        StreamStep("plan-free-motion", ("q0", "#q1"), ("#t0",)),
        ActionStep("move_base", ("q0", "#q1", "#t0")),
        StreamStep("inverse-kinematics", (obj, "#g0", "#q1"), ("#a0",)),
        StreamStep("move-free-arm", ("#a0",), ("#t1",)),
        ActionStep("pick", (obj, "#g0", "#q1", "#a0", "#t1")),
    )
    actions = tuple(op for op in ops if isinstance(op, ActionStep))
    return Skeleton(actions=actions, operators=ops, cost=2.0, index=index)


PICK_DECISIONS = {
    "sample-grasp-direction": Decision("discrete", DIRECTIONS),
    "sample-base-position": Decision("continuous", dim=2),
}


def pick_runner(good_direction: str | None = "+X", base_ok: bool = True,
                ik_fail_p: float = 0.3, **kw: Any) -> TableRunner:
    """Only `good_direction` has a grasp; bases with seed[0] < 0.5 are free; IK is random."""

    def grasp(step, inputs, choice, rng):
        return ok([f"grasp{inputs[1]}"]) if inputs[1] == good_direction else fail("blocked")

    def base(step, inputs, choice, rng):
        if not base_ok:
            return fail("no-base-pose")
        seed = np.asarray(choice, dtype=float)
        return ok([tuple(np.round(seed, 6))]) if seed[0] < 0.5 else fail("base-collision")

    def motion(step, inputs, choice, rng):
        return ok([f"path->{inputs[1]}"], cost=1.0 + 2.0 * float(inputs[1][1]))

    def ik(step, inputs, choice, rng):
        return fail("ik-unreachable") if rng.random() < ik_fail_p else ok([f"conf{inputs[1]}"])

    rules = {"sample-grasp": grasp, "sample-base-position": base,
             "plan-free-motion": motion, "inverse-kinematics": ik,
             "move-free-arm": lambda s, i, c, r: ok(["arm-path"], cost=0.5)}
    return TableRunner(dict(PICK_DECISIONS), rules, **kw)


# --- a bare problem: continuous decisions whose failures keep their parents alive -------------

def chain_skeleton(names: tuple[str, ...], index: int = 0) -> Skeleton:
    """Streams n0 -> n1 -> ... each taking the previous output; a final action uses them all."""
    ops: list[Step] = []
    prev: tuple[str, ...] = ()
    outs = []
    for i, name in enumerate(names):
        out = f"#x{i}"
        ops.append(StreamStep(name, prev, (out,)))
        prev = (out,)
        outs.append(out)
    ops.append(ActionStep("finish", tuple(outs)))
    return Skeleton(actions=(ops[-1],), operators=tuple(ops), cost=float(len(names)), index=index)
