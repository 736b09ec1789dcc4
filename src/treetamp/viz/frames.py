"""The replay of a plan as images: a fresh World with the robot's meshes, framed and rendered.

This runs only after `solve` has returned (and its times were taken), in its own World, so
rendering never counts towards, nor disturbs, the planner's reported time (issue 7).

Cost: TinyRenderer draws the Panda's visual meshes in ~0.1 s per 320x240 frame on one core;
a replay is ~60-75 frames, so a GIF takes several seconds. That is why holds are single
frames with a long duration instead of repeated images.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import treetamp.world  # noqa: F401,I001  (first: it imports pybullet without its banner)
import pybullet as p  # noqa: E402

from treetamp.viz.camera import Camera, frame_plan, render
from treetamp.viz.replay import Timeline, build_timeline, show_pose
from treetamp.viz.video import check_path, write_animation
from treetamp.world.scenario import SceneSpec
from treetamp.world.sim import World

BASE_COLOUR = (0.25, 0.27, 0.32, 1.0)     # the footprint box, dark so the white arm stands out
REGION_COLOUR = (0.55, 0.86, 0.45, 1.0)   # light green; opaque (TinyRenderer ignores alpha)
REGION_EDGE = (0.22, 0.55, 0.2, 1.0)      # a darker rim, so a region reads as a tray at 320x240
REGION_THICKNESS = 0.002                  # m: a sheet on the table top, above it against z-fighting
REGION_RIM = 0.008                        # m, width of the rim strips


@dataclass(frozen=True)
class Replay:
    frames: list[np.ndarray]
    seconds: list[float]
    camera: Camera

    @property
    def duration(self) -> float:
        return float(sum(self.seconds))


@dataclass(frozen=True)
class ReplayFile:
    path: str
    frames: int
    width: int
    height: int
    duration_s: float
    bytes: int
    render_s: float

    def summary(self) -> str:
        return (f"wrote {self.path}: {self.frames} frames, {self.width}x{self.height}, "
                f"{self.duration_s:.1f} s, {self.bytes / 1e6:.2f} MB (rendered in {self.render_s:.1f} s)")


def replay_world(spec: SceneSpec) -> World:
    """A World for looking at: the robot with its visual meshes, the footprint coloured, the
    scene's regions drawn on their tables. Never plan or validate in it (see draw_regions)."""
    world = World(spec, visual_robot=True)
    p.changeVisualShape(world.robot, -1, rgbaColor=BASE_COLOUR, physicsClientId=world.cid)
    # The grasp probe is parked under the floor; keep it out of every picture.
    p.resetBasePositionAndOrientation(world.probe, (0, 0, -50), (0, 0, 0, 1), physicsClientId=world.cid)
    draw_regions(world)
    return world


def _sheet(world: World, centre, half) -> int:
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=REGION_COLOUR,
                              physicsClientId=world.cid)
    return p.createMultiBody(0, -1, vis, basePosition=centre, physicsClientId=world.cid)


def draw_regions(world: World) -> list[int]:
    """Each of the scene's regions as a thin flat rectangle on its table top: a light green
    sheet with a darker rim. Visual shapes only (no collision shape: ray tests, contact
    queries and the collision checker never see them), and not in world.bodies, so the
    World's logic and reload() ignore them. Only for a World that is looked at, never one
    used for planning or validation. Returns the body ids."""
    out: list[int] = []
    for g in world.spec.regions:
        top = world.spec.support_top(g.on)
        (cx, cy), (sx, sy) = g.center, g.size
        t = REGION_THICKNESS / 2
        out.append(_sheet(world, (cx, cy, top + t), (sx / 2, sy / 2, t)))
        r = min(REGION_RIM, sx / 4, sy / 4) / 2
        rims = [((cx, cy + sy / 2 - r), (sx / 2, r)), ((cx, cy - sy / 2 + r), (sx / 2, r)),
                ((cx + sx / 2 - r, cy), (r, sy / 2)), ((cx - sx / 2 + r, cy), (r, sy / 2))]
        for (x, y), (hx, hy) in rims:    # a hair above the sheet, so the rim wins the depth test
            body = _sheet(world, (x, y, top + 2 * t + 0.0005), (hx, hy, 0.0005))
            p.changeVisualShape(body, -1, rgbaColor=REGION_EDGE, physicsClientId=world.cid)
            out.append(body)
    return out


def render_replay(spec: SceneSpec, segments: Sequence, width: int = 320, height: int = 240,
                  fps: float = 12.5, max_seconds: float | None = None, retreat: bool = True) -> Replay:
    """Every frame of the plan's replay, with how long each is shown."""
    world = replay_world(spec)
    try:
        timeline: Timeline = build_timeline(world, segments, fps, max_seconds, retreat)
        cam = frame_plan(world, timeline.base_path, width, height)
        frames: list[np.ndarray] = []
        seconds: list[float] = []
        prev = None
        for pose in timeline.poses:
            key = (pose.token, pose.base, pose.arm, pose.fingers)
            if key == prev:             # a hold of the last pose: show that image longer
                seconds[-1] += pose.seconds
                continue
            show_pose(world, pose)
            frames.append(render(world, cam))
            seconds.append(pose.seconds)
            prev = key
        return Replay(frames, seconds, cam)
    finally:
        world.close()


def write_replay(spec: SceneSpec, segments: Sequence, path: str | Path, **opts) -> ReplayFile:
    """Render the replay and write it as .gif or .mp4 (by the path's extension)."""
    check_path(path)                    # fail before spending seconds on rendering
    t0 = time.perf_counter()
    rep = render_replay(spec, segments, **opts)
    size = write_animation(rep.frames, rep.seconds, path)
    h, w = rep.frames[0].shape[:2]
    return ReplayFile(str(path), len(rep.frames), w, h, rep.duration, size, time.perf_counter() - t0)

