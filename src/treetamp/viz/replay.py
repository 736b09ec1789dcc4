"""A plan's segments turned into a timed sequence of robot poses, for the GIF and the GUI.

The segments are those of `SolveResult.segments`, in the order world/validate.py replays
them: BaseTraj, ArmTraj, ("attach", obj, Grasp), ("detach", obj). As in validate, the
logical state is kept by a World (apply_base, apply_arm, attach, detach); each pose keeps a
snapshot token of it plus the scratch robot configuration to draw, so a renderer only has
to `restore` and `set_robot`.

Timing: each motion gets a duration from its length (base ~0.5 m/s, arm ~2 rad/s), clipped
so a short motion is still visible and a long one does not dominate, then the whole replay
is scaled to at most `max_seconds`. Poses are sampled by arc length with ease-in/ease-out
so the robot starts and stops smoothly. Frames where nothing moves (the start, the end) are
one pose with a long duration, not repeated images: the GIF stays small and quick to render.

When the plan ends with a grasp or a release (a Holding goal ends with the hand closed on
the box, a place plan with it open round the placed box), the hand backs out to where its
last arm motion came from (display only, `retreat=True`): carrying the box after a grasp,
empty after a release, so a viewer can see the box is held, or is left standing where it
was set down. The hand came in along that line, so the retreat passes through space the
plan itself used. A grasp or release with more plan after it gets no retreat: the plan's own
next arm motion starts at that hand pose.

Duration: `max_seconds=None` gives 6 s for one grasp and 4 s more for each further grasp or
release (a pick-and-place is 10 s), at most 30 s, so a rearrangement is not a blur.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from treetamp.world import robot as R
from treetamp.world.motion import base_diff, plain_diff
from treetamp.world.sim import World
from treetamp.world.types import ArmTraj, BaseTraj, Grasp

BASE_SPEED = 0.5            # m/s (turning counts 0.25 m per rad, as in base path lengths)
ARM_SPEED = 2.0             # rad/s, joint-space norm
MOTION_S = (0.8, 2.2)       # clip of one motion's duration, s
CLOSE_S = 0.5               # fingers closing
RETREAT_S = 0.6
START_HOLD_S = 0.5
END_HOLD_S = 1.0
AUTO_SECONDS = (6.0, 4.0, 30.0)   # max_seconds=None: first grasp, each further grasp/release, cap


def auto_seconds(segments: Sequence) -> float:
    """The default length of a replay: longer for plans that pick and place more boxes."""
    events = sum(1 for s in segments if isinstance(s, tuple) and s and s[0] in ("attach", "detach"))
    first, more, cap = AUTO_SECONDS
    return min(cap, first + more * max(0, events - 1))


@dataclass(frozen=True)
class Pose:
    """One frame: the logical state to restore and the robot configuration to draw."""

    token: int
    base: tuple[float, float, float]
    arm: tuple[float, ...]
    fingers: float
    seconds: float                 # how long this frame stays on screen
    moving: bool = True            # False for holds (start, end)


@dataclass(frozen=True)
class Timeline:
    poses: list[Pose]
    base_path: list[tuple[float, float, float]]    # every base waypoint, for framing

    @property
    def seconds(self) -> float:
        return sum(p.seconds for p in self.poses)


def _ease(t: np.ndarray) -> np.ndarray:
    return t * t * (3 - 2 * t)


def sample_path(points: Sequence[np.ndarray], n: int,
                diff: Callable[[np.ndarray, np.ndarray], np.ndarray],
                weights: np.ndarray | None = None) -> list[np.ndarray]:
    """n points along a piecewise-linear path, evenly spaced in eased arc length (ends included)."""
    pts = [np.asarray(x, dtype=float) for x in points]
    if len(pts) == 1 or n <= 1:
        return [pts[-1]] * max(1, n)
    w = np.ones(len(pts[0])) if weights is None else weights
    seg = np.array([np.linalg.norm(diff(a, b) * w) for a, b in zip(pts, pts[1:])])
    cum = np.r_[0.0, np.cumsum(seg)]
    if cum[-1] <= 1e-12:
        return [pts[-1]] * n
    out = []
    for s in _ease(np.linspace(0.0, 1.0, n)) * cum[-1]:
        i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        f = 0.0 if seg[i] <= 1e-12 else (s - cum[i]) / seg[i]
        out.append(pts[i] + diff(pts[i], pts[i + 1]) * f)
    return out


def _duration(length: float, speed: float) -> float:
    return float(np.clip(length / speed, *MOTION_S))


def build_timeline(world: World, segments: Sequence, fps: float = 12.5,
                   max_seconds: float | None = None, retreat: bool = True) -> Timeline:
    """Walk the plan on `world` (which must be at the scene's initial state) and time every frame.

    `max_seconds` None: auto_seconds(segments). Raises ValueError for a segment it does not
    know (the plan is not replayable)."""
    if max_seconds is None:
        max_seconds = auto_seconds(segments)
    # Pass 1: what moves, for how long (before scaling to max_seconds).
    motions: list[tuple[str, object, float]] = []
    for seg in segments:
        if isinstance(seg, BaseTraj):
            motions.append(("base", seg, _duration(seg.length, BASE_SPEED)))
        elif isinstance(seg, ArmTraj):
            motions.append(("arm", seg, _duration(seg.length, ARM_SPEED)))
        elif isinstance(seg, tuple) and len(seg) == 3 and seg[0] == "attach" and isinstance(seg[2], Grasp):
            motions.append(("attach", seg, CLOSE_S))
        elif isinstance(seg, tuple) and len(seg) == 2 and seg[0] == "detach":
            motions.append(("detach", seg, CLOSE_S))
        else:
            raise ValueError(f"cannot replay segment {type(seg).__name__}: {seg!r:.80}")
    # The retreat follows the plan's final segment when that is a grasp or a release that
    # came right after an arm motion.
    last_grasp = len(motions) - 1 if motions and motions[-1][0] in ("attach", "detach") else None
    do_retreat = (retreat and last_grasp is not None and last_grasp > 0
                  and motions[last_grasp - 1][0] == "arm"
                  and len(motions[last_grasp - 1][1].path) >= 2)      # type: ignore[union-attr]
    moving = sum(m[2] for m in motions) + (RETREAT_S if do_retreat else 0.0)
    budget = max_seconds - START_HOLD_S - END_HOLD_S
    scale = min(1.0, budget / moving) if moving > 0 else 1.0
    dt = 1.0 / fps

    def frames(seconds: float) -> int:
        return max(2, int(round(seconds * scale * fps)))

    # Pass 2: sample poses while the world follows the plan.
    poses: list[Pose] = []
    base_path = [tuple(world.base)]
    tok = world.save()
    poses.append(Pose(tok, world.base, world.arm, world.fingers, START_HOLD_S, moving=False))
    for i, (kind, seg, secs) in enumerate(motions):
        if kind == "base":
            way = [np.array(c.as_tuple()) for c in seg.waypoints]           # type: ignore[union-attr]
            base_path += [tuple(map(float, q)) for q in way]
            for q in sample_path(way, frames(secs), base_diff, np.array([1.0, 1.0, 0.25]))[1:]:
                poses.append(Pose(tok, tuple(map(float, q)), world.arm, world.fingers, dt))
            world.apply_base(seg.waypoints[-1])                            # type: ignore[union-attr]
            tok = world.save()
        elif kind == "arm":
            path = [np.array(c, dtype=float) for c in seg.path]             # type: ignore[union-attr]
            for a in sample_path(path, frames(secs), plain_diff)[1:]:
                poses.append(Pose(tok, world.base, tuple(map(float, a)), world.fingers, dt))
            world.apply_arm(tuple(map(float, path[-1])))
            tok = world.save()
        elif kind == "attach":
            _, obj, grasp = seg                                             # type: ignore[misc]
            shut = max(0.0, min(R.FINGER_OPEN, grasp.width / 2))
            for f in np.linspace(world.fingers, shut, frames(secs))[1:]:
                poses.append(Pose(tok, world.base, world.arm, float(f), dt))
            world.attach(obj, grasp)
            tok = world.save()
        else:                                                               # detach
            world.detach(seg[1])                                            # type: ignore[index]
            tok = world.save()
            for f in np.linspace(poses[-1].fingers, world.fingers, frames(secs))[1:]:
                poses.append(Pose(tok, world.base, world.arm, float(f), dt))
        if do_retreat and i == last_grasp:
            prev = motions[i - 1][1].path                                   # type: ignore[union-attr]
            back = [np.array(prev[-1], dtype=float), np.array(prev[-2], dtype=float)]
            for a in sample_path(back, frames(RETREAT_S), plain_diff)[1:]:
                poses.append(Pose(tok, world.base, tuple(map(float, a)), world.fingers, dt))
    last = poses[-1]
    poses.append(Pose(last.token, last.base, last.arm, last.fingers, END_HOLD_S, moving=False))
    return Timeline(poses, base_path)


def show_pose(world: World, pose: Pose) -> None:
    """Put the simulator at a frame's pose: logical state, then the scratch robot and held box."""
    world.restore(pose.token)
    world.set_robot(pose.base, pose.arm, pose.fingers)
    world.place_held(pose.base, pose.arm)

