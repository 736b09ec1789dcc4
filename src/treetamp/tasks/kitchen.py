"""The kitchen task, written with the public task API only (as a user's task would be).

Regions of `kind: sink` and `kind: stove` in the scene; `clean` needs the box standing in a
sink region, `cook` in a stove region and cleaned first. Goals `(Cleaned B)`, `(Cooked B)`,
with the robot's `(On B S)`, `(Holding B)`, `(AtPose B p-B)`. Unlike PDDLStream's kuka
example, cooking keeps the box cleaned, so `(and (Cleaned B) (Cooked B))` is one visit each.
"""
from __future__ import annotations

from pathlib import Path

from treetamp.tasks.task import Task, register, symbolic
from treetamp.world.goals import parse_goal

DOMAIN = Path(__file__).resolve().parent.parent / "data" / "kitchen_domain.pddl"


def kitchen_facts(spec) -> list[str]:
    """(Sink R) / (Stove R) for the regions of those kinds, and each box a goal wants
    cleaned or cooked may be set down in every sink and stove region."""
    sinks = [r.name for r in spec.regions if r.kind == "sink"]
    stoves = [r.name for r in spec.regions if r.kind == "stove"]
    facts = [f"(Sink {r})" for r in sinks] + [f"(Stove {r})" for r in stoves]
    goal = parse_goal(spec.goal)
    for f in goal:
        if f[0] in ("cleaned", "cooked") and not sinks:
            raise spec.goal_error(0, f"the goal wants {f[1]} {f[0]}, but no region has kind: sink")
        if f[0] == "cooked" and not stoves:
            raise spec.goal_error(0, f"the goal wants {f[1]} cooked, but no region has kind: stove")
    for box in dict.fromkeys(f[1] for f in goal if f[0] in ("cleaned", "cooked")):
        surfaces = sinks + (stoves if ("cooked", box) in goal else [])
        facts += [f"(Placeable {box} {r})" for r in surfaces]
    return facts


task = register(Task(
    name="kitchen",
    description="clean boxes in a sink region, cook them on a stove region (after "
                "PDDLStream's kuka): goals (Cleaned B), (Cooked B), with On/Holding/AtPose",
    domain=DOMAIN, facts=kitchen_facts, replay={"clean": symbolic, "cook": symbolic}))
