"""A camera that frames a plan: the tables, the robot's whole base path, seen from its side.

The camera is kept in pybullet's debug-visualizer convention (target, distance, yaw, pitch
in degrees) so that the headless GIF and the `--gui` window show the same view. pybullet's
yaw 0 puts the eye on the -y side of the target; the eye's azimuth is yaw - 90 degrees.

Choosing the view: the robot ends at its grasp base facing the target, so the camera looks
from the robot's side of the table (the table then never hides the arm), turned away from
the robot's back (the robot would hide the box). Among a few such azimuths the one with the
fewest obstacles on the line of sight to the target wins (ray tests in the scene), and the
distance is the smallest that keeps every corner of the framed volume inside the image.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import treetamp.world  # noqa: F401,I001  (first: it imports pybullet without its banner)
import pybullet as p  # noqa: E402

from treetamp.world.robot import BASE_SIZE
from treetamp.world.sim import World

ROBOT_HEIGHT = 1.25          # top of the arm when it reaches up, m
FOOTPRINT_R = 0.5 * math.hypot(BASE_SIZE[0], BASE_SIZE[1])
# Degrees: -35 sees the table top and still gives depth; steeper views look over tall obstacles.
PITCHES = (-35.0, -55.0)
FOV = 50.0                   # vertical field of view, degrees
# Degrees off the line from the target to the robot's grasp base; near 0 the robot hides the box.
SIDE_OFFSETS = tuple(float(a) for a in range(-150, 151, 15) if abs(a) >= 30)
FILL = 0.92                  # framed volume fills at most this much of the image (NDC)


@dataclass(frozen=True)
class Camera:
    target: tuple[float, float, float]
    distance: float
    yaw: float                # degrees, pybullet convention
    pitch: float              # degrees, negative looks down
    width: int = 320
    height: int = 240
    fov: float = FOV

    def view(self) -> list[float]:
        return p.computeViewMatrixFromYawPitchRoll(self.target, self.distance, self.yaw, self.pitch,
                                                   0.0, 2)

    def projection(self) -> list[float]:
        return p.computeProjectionMatrixFOV(self.fov, self.width / self.height, 0.05,
                                            self.distance * 4 + 10.0)

    def eye(self) -> np.ndarray:
        az, el = math.radians(self.yaw - 90.0), math.radians(-self.pitch)
        d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        return np.asarray(self.target) + self.distance * d


def framed_points(world: World, base_path: Iterable[Sequence[float]]) -> np.ndarray:
    """Corners of what must be in view: every table, and the robot's volume along its path."""
    pts: list[tuple[float, float, float]] = []
    for t in world.spec.tables:
        (cx, cy), (sx, sy, h) = t.center, t.size
        for dx in (-sx / 2, sx / 2):
            for dy in (-sy / 2, sy / 2):
                pts += [(cx + dx, cy + dy, 0.0), (cx + dx, cy + dy, h)]
    for q in base_path:
        for dx in (-FOOTPRINT_R, FOOTPRINT_R):
            for dy in (-FOOTPRINT_R, FOOTPRINT_R):
                pts += [(q[0] + dx, q[1] + dy, 0.0), (q[0] + dx, q[1] + dy, ROBOT_HEIGHT)]
    return np.array(pts, dtype=float)


def _ndc_extent(cam: Camera, pts: np.ndarray) -> float:
    """Largest |x| or |y| of the points in normalised device coordinates (1 = image border)."""
    view = np.array(cam.view()).reshape(4, 4, order="F")
    proj = np.array(cam.projection()).reshape(4, 4, order="F")
    h = np.c_[pts, np.ones(len(pts))] @ (proj @ view).T
    w = h[:, 3]
    if np.any(w <= 1e-6):          # a point behind the eye: certainly not framed
        return math.inf
    return float(np.max(np.abs(h[:, :2] / w[:, None])))


def _ndc_centre(cam: Camera, pts: np.ndarray) -> tuple[float, float]:
    view = np.array(cam.view()).reshape(4, 4, order="F")
    proj = np.array(cam.projection()).reshape(4, 4, order="F")
    h = np.c_[pts, np.ones(len(pts))] @ (proj @ view).T
    xy = h[:, :2] / h[:, 3:4]
    c = (xy.min(axis=0) + xy.max(axis=0)) / 2
    return float(c[0]), float(c[1])


def fit(cam: Camera, pts: np.ndarray, rounds: int = 3) -> Camera:
    """Centre the points' image (move the camera sideways and up/down), then fit the distance.

    Perspective makes the framed volume's image lopsided (the near floor corners low, the
    far top corners high); centring it lets the distance shrink, so the scene fills the frame."""
    cam = fit_distance(cam, pts)
    for _ in range(rounds):
        view = np.array(cam.view()).reshape(4, 4, order="F")
        right, up = view[0, :3], view[1, :3]          # camera axes in world coordinates
        cx, cy = _ndc_centre(cam, pts)
        half_h = cam.distance * math.tan(math.radians(cam.fov) / 2)
        half_w = half_h * cam.width / cam.height
        target = np.asarray(cam.target) + right * cx * half_w + up * cy * half_h
        cam = fit_distance(Camera(tuple(map(float, target)), cam.distance, cam.yaw, cam.pitch,
                                  cam.width, cam.height, cam.fov), pts)
    return cam


def fit_distance(cam: Camera, pts: np.ndarray) -> Camera:
    """The smallest distance (bisection) at which every point lies inside the image."""
    lo, hi = 0.5, 1.0
    while _ndc_extent(_with(cam, hi), pts) > FILL and hi < 100:
        lo, hi = hi, hi * 2
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _ndc_extent(_with(cam, mid), pts) > FILL else (lo, mid)
    return _with(cam, hi)


def _with(cam: Camera, distance: float) -> Camera:
    return Camera(cam.target, distance, cam.yaw, cam.pitch, cam.width, cam.height, cam.fov)


def _blocked(world: World, eye: np.ndarray, look_at: Sequence[Sequence[float]], skip: set[int]) -> np.ndarray:
    """For each point, whether the line from the eye to it is cut by a scene body."""
    hits = p.rayTestBatch([tuple(eye)] * len(look_at), [tuple(x) for x in look_at],
                          physicsClientId=world.cid)
    return np.array([h[0] >= 0 and h[0] not in skip for h in hits])


def _sight_points(world: World, base_path: Sequence[Sequence[float]]) -> tuple[list, np.ndarray]:
    """What the viewer must see, with weights: the target and the hand (most), the regions
    boxes are put in, the base path."""
    pts: list[tuple[float, float, float]] = []
    weights: list[float] = []
    box = world.box_poses.get(world.spec.target)
    if box is not None:
        pts.append(tuple(box[:3]))
        weights.append(4.0)
    for g in world.spec.regions:
        pts.append((g.center[0], g.center[1], world.spec.support_top(g.on) + 0.02))
        weights.append(2.0)
    end = base_path[-1]
    pts += [(end[0], end[1], 0.9), (end[0], end[1], 0.45)]      # shoulder and base top at the grasp
    weights += [3.0, 1.0]
    for q in base_path[:-1]:
        pts.append((q[0], q[1], 0.6))
        weights.append(1.0)
    return pts, np.array(weights)


def frame_plan(world: World, base_path: Sequence[Sequence[float]], width: int = 320,
               height: int = 240) -> Camera:
    """A camera for the replay of a plan whose base passes through `base_path` (x, y, yaw)."""
    base_path = list(base_path) or [tuple(world.spec.robot_base)]
    pts = framed_points(world, base_path)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.35 * hi[2])
    box = world.box_poses.get(world.spec.target)
    end = base_path[-1]
    towards = box[:2] if box is not None else target[:2]
    robot_side = math.degrees(math.atan2(end[1] - towards[1], end[0] - towards[0]))
    look, weights = _sight_points(world, base_path)
    skip = {world.bodies["floor"], world.robot, world.probe}
    if world.spec.target in world.bodies:
        skip.add(world.bodies[world.spec.target])
    best: tuple[float, Camera] | None = None
    for pitch in PITCHES:
        for off in SIDE_OFFSETS:
            cam = fit(Camera(target, 3.0, robot_side + off + 90.0, pitch, width, height), pts)
            hidden = float(weights @ _blocked(world, cam.eye(), look, skip))
            # Hidden things cost most; then prefer the usual view, then a tight frame.
            score = 10.0 * hidden + abs(abs(off) - 55.0) / 30.0 + (pitch != PITCHES[0]) + cam.distance / 10
            if best is None or score < best[0]:
                best = (score, cam)
    assert best is not None
    return best[1]


def render(world: World, cam: Camera) -> np.ndarray:
    """One RGB image (height x width x 3, uint8) with pybullet's CPU renderer (no display needed)."""
    _, _, rgba, _, _ = p.getCameraImage(cam.width, cam.height, cam.view(), cam.projection(),
                                        renderer=p.ER_TINY_RENDERER, shadow=0,
                                        lightDirection=(0.4, -0.6, 1.0),
                                        flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=world.cid)
    img = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)
    return np.ascontiguousarray(img[:, :, :3])
