"""The robot's base task, which every task extends: drive (`move-free-base`), `pick`, `place`.

Its PDDL is data/pick_domain.pddl and data/pick_stream.pddl; its streams are
streams/pick_map.py's stream map over the PlaceStreams of a World. What a task adds is
merged in here (`task_files`), and a scene becomes the task's problem here
(`problem_text`): boxes at their initial poses `p-BOX`, the robot at q0, one
`(Placeable BOX SURFACE)` per place a box may be set down, then the task's own facts.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from treetamp.errors import InputError
from treetamp.lang.ast import Domain, ForallEffect, Literal, Atom, Param, StreamFile
from treetamp.lang.pddl import load_domain, parse_domain
from treetamp.lang.streams import load_streams, parse_streams
from treetamp.tasks.task import Task, register
from treetamp.world.goals import initial_pose_name, on_problem, parse_goal

DATA = Path(__file__).resolve().parent.parent / "data"
BASE_ACTIONS = ("move-free-base", "pick", "place", "unstack", "stack")

register(Task(name="pick", description="drive, pick and place boxes: goals (Holding B), "
                                       "(On B SURFACE), (AtPose B p-B)"))


@dataclass
class Robot:
    """What a task's stream map and actions get: the planning World, its streams (pick and
    place samplers, IK, motion; streams/place.py) and the scene."""

    world: Any
    streams: Any
    spec: Any


@functools.lru_cache(maxsize=1)
def base_files() -> tuple[Domain, StreamFile]:
    """The robot's domain and stream file, parsed once per process (frozen data)."""
    domain = load_domain(DATA / "pick_domain.pddl")
    return domain, load_streams(DATA / "pick_stream.pddl", domain)


def _text(source: str | Path, what: str, task: Task) -> tuple[str, str]:
    if isinstance(source, Path) or ("(" not in str(source) and Path(str(source)).is_file()):
        path = Path(source)
        try:
            return path.read_text(), str(path)
        except OSError as exc:
            raise InputError(f"cannot read the task's {what} file: {exc.strerror}", str(path)) from None
    return str(source), f"<task {task.name}: {what}>"


# The shuffle guards (data/pick_domain.pddl): `place` adds (Released BOX), which the next
# pick of that box refuses, and `pick` adds (Taken POSE), which setting the box down there
# refuses, so K* does not fill its answers with loops that only shuffle a box.
# An action a task adds may be why a box is wanted again (cleaned in the sink, now to the
# stove), so it clears both when merged.
_CLEAR_GUARDS = tuple(ForallEffect((Param("?guard"),), (Literal(Atom(g, ("?guard",)), False),))
                      for g in ("released", "taken"))


def has_stacks(spec) -> bool:
    """A box on a box, or a goal (On A B) with B a box: the stack extension is needed."""
    boxes = {b.name for b in spec.boxes}
    return any(b.on in boxes for b in spec.boxes) or any(
        f[0] == "on" and f[2] in boxes for f in parse_goal(spec.goal))


def has_putback(spec) -> bool:
    """A goal (AtPose B p-B): the put-back extension is needed."""
    return any(f[0] == "atpose" for f in parse_goal(spec.goal))


@functools.lru_cache(maxsize=1)
def stack_files() -> tuple[Domain, StreamFile]:
    """The robot's files with the stack extension (data/stack_*.pddl) merged in."""
    return _extended(base_files(), "stack")


def _extended(files: tuple[Domain, StreamFile], name: str) -> tuple[Domain, StreamFile]:
    """`files` with the extension data/NAME_domain.pddl and NAME_stream.pddl merged in."""
    domain, streams = files
    domain = parse_domain((DATA / f"{name}_domain.pddl").read_text(), str(DATA / f"{name}_domain.pddl"),
                          base=domain)
    extra = load_streams(DATA / f"{name}_stream.pddl", domain)
    return domain, _joined(streams, extra, extra.file)


@functools.lru_cache(maxsize=4)
def extension_files(stacks: bool, putback: bool) -> tuple[Domain, StreamFile]:
    """The robot's files with the extensions a scene needs: stacks (data/stack_*.pddl) and
    put-back (data/putback_*.pddl: placing by its own IK and arm-motion facts)."""
    files = stack_files() if stacks else base_files()
    return _extended(files, "putback") if putback else files


def scene_files(task: Task, spec) -> tuple[Domain, StreamFile]:
    """task_files with the extensions `spec` needs."""
    return task_files(task, has_stacks(spec), has_putback(spec))


def _joined(streams: StreamFile, extra: StreamFile, file: str) -> StreamFile:
    return StreamFile(streams.name, streams.streams + extra.streams,
                      streams.functions + extra.functions, streams.predicates + extra.predicates,
                      streams.rules + extra.rules, file, streams.warnings + extra.warnings)


@functools.lru_cache(maxsize=32)
def task_files(task: Task, stacks: bool = False, putback: bool = False) -> tuple[Domain, StreamFile]:
    """The robot's domain and streams (with the stack extension when `stacks`, the put-back
    one when `putback`) with the task's merged in; InputError (file:line:col) for bad PDDL
    or an action the task does not say how to replay."""
    domain, streams = extension_files(stacks, putback)
    if task.domain is not None:
        text, file = _text(task.domain, "domain", task)
        domain = parse_domain(text, file, base=domain)
        added = [a for a in domain.actions if a.name not in BASE_ACTIONS]
        domain = replace(domain, actions=tuple(
            replace(a, effects=tuple(a.effects) + _CLEAR_GUARDS) if a in added else a
            for a in domain.actions))
        missing = [a.name for a in added if a.name not in {k.lower() for k in task.replay}]
        if missing:
            raise InputError(f"task {task.name}: no replay for action(s) {', '.join(missing)}; give "
                             "Task(replay={name: callable}) (tasks.symbolic for an action that "
                             "moves nothing)", file)
    if task.streams is not None:
        text, file = _text(task.streams, "stream", task)
        streams = _joined(streams, parse_streams(text, file, domain), file)
    return domain, streams


def placements(spec, aside: bool) -> dict[str, tuple[str, ...]]:
    """Where each box may be set down: the surfaces the goal puts it on and, with `aside`,
    the table it stands on (moving it out of the way of another)."""
    out: dict[str, list[str]] = {}
    boxes = {b.name for b in spec.boxes}
    for f in parse_goal(spec.goal):
        if f[0] == "on" and f[2] not in boxes:        # onto a box: (Stackable A B) instead
            out.setdefault(f[1], []).append(f[2])
    if aside:
        tables = {t.name for t in spec.tables}
        for b in spec.boxes:
            table = _table_below(spec, b)
            if table in tables and table not in out.get(b.name, ()):
                out.setdefault(b.name, []).append(table)
    return {b: tuple(v) for b, v in out.items()}


def goal_boxes(spec, placeable: dict[str, tuple[str, ...]], extra: tuple[str, ...]) -> frozenset[str] | None:
    """The boxes a plan without setting anything aside can use: those the goal, a placement
    or a task fact names; None (every box) where stacks stand (taking a box off one is a
    move of a box no goal names). The first tier gives only these (Graspable B): a box it
    may pick but nowhere set down can only end a plan holding it, so no plan loses a box;
    the optimistic problem of 3 targets among 50 boxes shrinks from every box's grasps,
    bases and motions (Fast Downward's translation 5.8 of K*'s 7.1 s) to the targets'."""
    if has_stacks(spec):
        return None
    boxes = {b.name for b in spec.boxes}
    named = {a for f in parse_goal(spec.goal) for a in f[1:] if a in boxes} | set(placeable)
    words = {w.strip("()") for f in extra for w in f.split()}
    return frozenset(named | (words & boxes))


def _table_below(spec, box) -> str:
    """The table (or obstacle, floor) a box stands on, through the boxes of its stack."""
    names = {b.name: b for b in spec.boxes}
    seen = set()
    while box.on in names and box.name not in seen:
        seen.add(box.name)
        box = names[box.on]
    return box.on


def problem_text(spec, domain_name: str = "pick", placeable: dict[str, tuple[str, ...]] | None = None,
                 extra: tuple[str, ...] = (), graspable: frozenset[str] | None = None) -> str:
    """The problem of a scene: boxes at their initial poses, the robot at q0, a
    (Placeable BOX SURFACE) fact for each place a box may be set down, and `extra` facts.
    `graspable`: the boxes that get (Graspable B) (default: every box)."""
    placeable = placeable or {}
    # (AtPose B p-B) goals: B may be set down where it started (put back after moving it).
    back = {f[1] for f in parse_goal(spec.goal) if f[0] == "atpose"}
    objects = ["q0"] + [t.name for t in spec.tables] + [r.name for r in spec.regions]
    facts = ["(BaseConf q0)", "(AtBase q0)", "(HandEmpty)", "(CanMove)", "(= (ManipCost) 1)"]
    facts += [f"(Surface {t.name})" for t in spec.tables] + [f"(Surface {r.name})" for r in spec.regions]
    for b in spec.boxes:
        p = initial_pose_name(b.name)
        objects += [b.name, p]
        if graspable is None or b.name in graspable:
            facts.append(f"(Graspable {b.name})")
        facts += [f"(Pose {b.name} {p})", f"(AtPose {b.name} {p})", f"(Supported {b.name} {p} {b.on})"]
        bottom = spec.bottom(b)
        facts += [f"(Supported {b.name} {p} {r.name})" for r in spec.regions
                  if r.on == b.on and on_problem(spec, b.name, b.pose[0], b.pose[1], bottom, b.pose[2],
                                                 r.name) is None]
        facts += [f"(Placeable {b.name} {s})" for s in placeable.get(b.name, ())]
        if b.name in back:
            facts.append(f"(PlacePose {b.name} {p})")
    goal = spec.goal
    if has_stacks(spec):
        facts += _stack_facts(spec)
        goal = _stack_goal(spec)
    facts += list(extra)
    return (f"(define (problem {spec.name})\n  (:domain {domain_name})\n  (:objects {' '.join(objects)})\n"
            f"  (:init {' '.join(facts)})\n  (:goal {goal})\n  (:metric minimize (total-cost)))\n")


def _stack_goal(spec) -> str:
    """The goal with (On A B), B a box, as (OnBox A B): the same states, no axiom."""
    boxes = {b.name for b in spec.boxes}
    facts = [("onbox",) + f[1:] if f[0] == "on" and f[2] in boxes else f for f in parse_goal(spec.goal)]
    return "(and " + " ".join("(" + " ".join(f) + ")" for f in facts) + ")"


def _stack_facts(spec) -> list[str]:
    """Which boxes are clear, which stand on a box (and at which pose), and which box a goal
    wants onto which."""
    boxes = {b.name for b in spec.boxes}
    under = {b.on for b in spec.boxes}
    facts = [f"(Clear {b.name})" for b in spec.boxes if b.name not in under]
    for b in spec.boxes:
        if b.on in boxes:
            facts += [f"(Stacked {b.name})", f"(OnBox {b.name} {b.on})",
                      f"(StackPose {b.name} {initial_pose_name(b.name)} {b.on})"]
    facts += [f"(Stackable {f[1]} {f[2]})" for f in parse_goal(spec.goal) if f[0] == "on" and f[2] in boxes]
    return facts


def base_conf(base):
    from treetamp.world.types import BaseConf

    return BaseConf(*map(float, base))


def stream_map(robot: Robot, task: Task) -> dict[str, Any]:
    """The robot's stream map plus the task's (a task's entry replaces the robot's)."""
    from treetamp.streams.pick_map import pick_stream_map

    out = pick_stream_map(robot.streams)
    if has_stacks(robot.spec):
        from treetamp.streams.pick_map import stack_stream_map

        out.update(stack_stream_map(robot.streams))
    if has_putback(robot.spec):
        from treetamp.streams.pick_map import putback_stream_map

        out.update(putback_stream_map(robot.streams))
    if task.stream_map is not None:
        out.update(task.stream_map(robot))
    return out


def actions(robot: Robot, task: Task) -> dict[str, Any]:
    """Action name -> its World update: the robot's, then the task's."""
    from treetamp.streams.pick_map import pick_actions

    out = pick_actions(robot.world)
    if task.actions is not None:
        out.update(task.actions(robot))
    return out


def replay_base(name: str, args, arm) -> tuple[list, Any]:
    """The motions of a robot action for the validator, and the arm after it. `arm` is the
    arm's configuration before it (None: unknown). A pick right where the arm already is
    (a box set down, cleaned, then picked up again with the same grasp) needs no motion."""
    if name == "move-free-base":
        traj = args[2]
        segs = ([traj.stow] if getattr(traj, "stow", None) is not None else []) + [traj]
        return segs, (traj.stow.path[-1] if getattr(traj, "stow", None) is not None else arm)
    if name in ("stack", "unstack"):          # (?o ?p ?s ...): the box below, then as place/pick
        args = args[:2] + args[3:]
    obj, grasp, conf, traj = args[0], args[2], args[4], args[5]
    segs = [] if _already_at(traj, arm) else [traj]
    segs.append(("attach", obj, grasp) if name in ("pick", "unstack") else ("detach", obj))
    return segs, tuple(getattr(conf, "joints", conf))


def _already_at(traj, arm) -> bool:
    path = getattr(traj, "path", None)
    if arm is None or not path:
        return False
    starts = max(abs(a - b) for a, b in zip(path[0], arm)) <= 1e-6
    ends = max(abs(a - b) for a, b in zip(path[-1], arm)) <= 1e-6
    return ends and not starts
