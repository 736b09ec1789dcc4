"""The object-centred view of DESIGN §7: height maps around a target, in the target's frame.

A `SceneRenderer` owns its own pybullet DIRECT client holding only the floor-standing
furniture, obstacles and boxes of a scene (never the robot: TinyRenderer's cost is in the
robot's meshes), and renders two height maps per target with the simulator's camera:

- fine: a `FINE_WINDOW` m square (1 cm pixels) for neighbours near the gripper's fingers,
- coarse: a `COARSE_WINDOW` m square showing table edges, floor obstacles and the reach ring.

Projection. TinyRenderer derives near/far from the projection matrix with the perspective
formulas (bullet3 issue #2628), so a true orthographic matrix renders nothing. We build our
own *telephoto* perspective matrix instead: the camera is `CAMERA_DISTANCE` m above the
target's bottom with a field of view that spans the window, which is orthographic to within
0.5 % over the heights that matter (+-0.5 m), and the depth buffer is linearised exactly.

Image convention (used everywhere in heuristics/): `img[c, u, v]`, channel c (0 fine,
1 coarse), row u along the target's +x axis (increasing x), column v along its +y axis.
Values are heights in metres relative to the target's bottom face, floor at -bottom, clipped to
[-HEIGHT_CLIP, HEIGHT_CLIP]. With this convention `np.rot90(img, k, axes=(1, 2))` is the view of
the scene turned by k*90 deg about the target (counter-clockwise), and the side directions
permute as +x -> +y -> -x -> -y -> +x (`rotate_direction_index`).
"""
from __future__ import annotations

import math
import os

import numpy as np
import treetamp.world  # noqa: F401,I001  (first: it imports pybullet without its banner)
import pybullet as p  # noqa: E402

from treetamp.streams import grasps as G
from treetamp.streams import ring as RG
from treetamp.world.client import RELOADS_PER_CLIENT, BulletClient, yaw_quat
from treetamp.world.types import DIRECTIONS, Direction

RES = 48                         # pixels per side, both scales
FINE_WINDOW = 0.48               # m (1 cm pixels)
COARSE_WINDOW = 3.36             # m (7 cm pixels): the base ring and its footprint
CAMERA_DISTANCE = 60.0           # m above the target's bottom (telephoto ~ orthographic)
DEPTH_ABOVE = 1.8                # m above the target bottom still inside the near plane
DEPTH_BELOW = 1.2                # m below it (the floor is at most 0.9 m below)
HEIGHT_CLIP = 1.0
N_SCALARS = 9                    # size (3), bottom height, geometric feasibility of the 5 directions
FEATURE_VERSION = 4               # 2: reach-ring features (reach.py) in the direction head;
                                  # 3: + approach-line features, base-network summary of the ring;
                                  # 4: + the approach line's clutter below the tool point

# Rotation by +90 deg about z maps direction index i (DIRECTIONS order +z,+x,-x,+y,-y) to ROT90[i].
_ROT90 = {Direction.PZ: Direction.PZ, Direction.PX: Direction.PY, Direction.PY: Direction.NX,
          Direction.NX: Direction.NY, Direction.NY: Direction.PX}
ROT90 = np.array([DIRECTIONS.index(_ROT90[d]) for d in DIRECTIONS])


def rotate_direction_index(k: int) -> np.ndarray:
    """perm with perm[i] = index of direction i after k quarter turns (counter-clockwise)."""
    perm = np.arange(len(DIRECTIONS))
    for _ in range(k % 4):
        perm = ROT90[perm]
    return perm


def rotate_labels(labels: np.ndarray, k: int) -> np.ndarray:
    """Direction-indexed values (last axis) of the turned scene: new[perm[i]] = old[i]."""
    perm = rotate_direction_index(k)
    out = np.empty_like(labels)
    out[..., perm] = labels
    return out


def rotate_scalars(scalars: np.ndarray, k: int) -> np.ndarray:
    """Scalars of the turned scene: x/y sizes swap on odd turns, geometric flags permute."""
    out = scalars.copy()
    if k % 2:
        out[..., 0], out[..., 1] = scalars[..., 1], scalars[..., 0]
    out[..., 4:9] = rotate_labels(scalars[..., 4:9], k)
    return out


def _perspective(fov_deg: float, near: float, far: float) -> list[float]:
    f = 1.0 / math.tan(math.radians(fov_deg) / 2)
    return [f, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / (near - far), -1,
            0, 0, 2 * far * near / (near - far), 0]


MAX_LINKS = 60                   # boxes per multibody (Bullet's own limit is higher)


class SceneRenderer(BulletClient):
    """A robot-free copy of a scene's geometry in its own pybullet client, for height maps.

    One client serves scene after scene: `reload(spec)` swaps the geometry and renders what a
    fresh renderer of `spec` renders, pixel for pixel, and what the separate bodies of the
    first version rendered (tests/test_heuristics_oneview.py). A new client per problem cost
    2-20 ms on a loaded machine; PyBullet's createMultiBody is ~0.15 ms a call, so the whole
    scene is one body (a shapeless base at the origin, every box a fixed link at its pose:
    composing with the identity is exact): ~0.3 ms a reload. Nothing here collides, so the
    links have no collision shape, and a box size's visual shape is made once (PyBullet
    never frees one)."""

    def __init__(self, spec=None) -> None:
        self.connect()
        self.spec = None
        self.sizes: dict[str, tuple[float, float, float]] = {}
        self.bottoms: dict[str, float] = {}
        self.poses: dict[str, tuple[float, float, float, float]] = {}
        self.loads = 0
        self._static: list[tuple[tuple, tuple, float]] = []     # tables, obstacles: (size, centre, yaw)
        self._bodies: list[int] = []
        self._shapes: dict[tuple[float, ...], int] = {}
        near, far = CAMERA_DISTANCE - DEPTH_ABOVE, CAMERA_DISTANCE + DEPTH_BELOW
        self._near, self._far = near, far
        self._proj = {w: _perspective(2 * math.degrees(math.atan(w / 2 / CAMERA_DISTANCE)), near, far)
                      for w in (FINE_WINDOW, COARSE_WINDOW)}
        if spec is not None:
            self.reload(spec)

    def reload(self, spec) -> None:
        """Hold scene `spec` instead of the current one (as World.reload)."""
        self.spec = spec
        self.loads += 1
        self._static = [(tuple(t.size), (t.center[0], t.center[1], t.size[2] / 2), 0.0) for t in spec.tables]
        self._static += [(tuple(o.size), (o.pose[0], o.pose[1], spec.bottom(o) + o.size[2] / 2), o.pose[2])
                         for o in spec.obstacles]
        self.sizes = {b.name: tuple(b.size) for b in spec.boxes}
        self.bottoms = {b.name: spec.bottom(b) for b in spec.boxes}
        self.poses = {b.name: (b.pose[0], b.pose[1], spec.bottom(b) + b.size[2] / 2, b.pose[2]) for b in spec.boxes}
        self._build()

    def show(self, spec) -> None:
        """Make sure the renderer holds `spec` (the same object): reload only on a change."""
        if self.spec is not spec:
            self.reload(spec)

    def _shape(self, size) -> int:
        half = tuple(s / 2 for s in size)
        vis = self._shapes.get(half)
        if vis is None:
            vis = self._shapes[half] = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=self.cid)
        return vis

    def _build(self) -> None:
        for body in self._bodies:
            p.removeBody(body, physicsClientId=self.cid)
        items = self._static + [(self.sizes[n], (x, y, z), yaw) for n, (x, y, z, yaw) in self.poses.items()]
        self._bodies = []
        for k in range(0, len(items), MAX_LINKS):
            chunk = items[k:k + MAX_LINKS]
            n = len(chunk)
            self._bodies.append(p.createMultiBody(
                0, -1, -1, linkMasses=[0.0] * n, linkCollisionShapeIndices=[-1] * n,
                linkVisualShapeIndices=[self._shape(size) for size, _, _ in chunk],
                linkPositions=[c for _, c, _ in chunk], linkOrientations=[yaw_quat(yaw) for _, _, yaw in chunk],
                linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n,
                linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * n, linkParentIndices=[0] * n,
                linkJointTypes=[p.JOINT_FIXED] * n, linkJointAxis=[(0.0, 0.0, 1.0)] * n,
                physicsClientId=self.cid))

    def sync(self, box_poses, hidden: tuple[str, ...] = ()) -> None:
        """Move the boxes to a world's poses {name: (x, y, z_centre, yaw)}; `hidden` ones go away."""
        changed = False
        for name, pose in box_poses.items():
            x, y, z, yaw = pose
            if name in hidden:
                x, y, z = 0.0, 0.0, -50.0
            if self.poses.get(name) != (x, y, z, yaw):
                self.poses[name] = (x, y, z, yaw)
                changed = True
        if changed:
            self._build()

    def height_maps(self, obj: str) -> np.ndarray:
        """(2, RES, RES) float32 heights around box `obj`, in its frame (module docstring)."""
        x, y, zc, yaw = self.poses[obj]
        bottom = zc - self.sizes[obj][2] / 2
        cam = bottom + CAMERA_DISTANCE
        up = (math.cos(yaw), math.sin(yaw), 0.0)
        view = p.computeViewMatrix((x, y, cam), (x, y, bottom), up, physicsClientId=self.cid)
        out = np.empty((2, RES, RES), dtype=np.float32)
        n, f = self._near, self._far
        for c, w in enumerate((FINE_WINDOW, COARSE_WINDOW)):
            img = p.getCameraImage(RES, RES, view, self._proj[w], renderer=p.ER_TINY_RENDERER,
                                   flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.cid)
            d = np.asarray(img[3], dtype=np.float64).reshape(RES, RES)
            z = f * n / (f - (f - n) * d)                      # distance along the view axis
            h = (CAMERA_DISTANCE - z)
            h = np.maximum(h, -bottom)                          # nothing hit: the floor
            # pybullet rows run against +x, columns against +y: flip both to img[u, v].
            out[c] = np.clip(h[::-1, ::-1], -HEIGHT_CLIP, HEIGHT_CLIP)
        return out



_SHARED: dict[int, SceneRenderer] = {}


def shared_renderer() -> SceneRenderer:
    """This process's SceneRenderer, for policies not given one (keyed by process id: a
    forked worker must not draw in its parent's client)."""
    pid = os.getpid()
    r = _SHARED.get(pid)
    if r is None or r.cid < 0 or r.loads >= RELOADS_PER_CLIENT:
        if r is not None:
            r.close()
        r = _SHARED[pid] = SceneRenderer()
    return r


def target_scalars(size, bottom: float) -> np.ndarray:
    """(N_SCALARS,) float32: box size, bottom height, and whether each direction fits the box at all."""
    geom = [0.0 if G.infeasible_reason(d, size) else 1.0 for d in DIRECTIONS]
    return np.array([size[0], size[1], size[2], bottom] + geom, dtype=np.float32)


# ---------------------------------------------------------------- base-candidate features
N_BASE_FEATURES = 18
FOOTPRINT_HALF = 0.27            # m: half side of the base footprint (0.25) plus a margin


def footprint_heights(coarse: np.ndarray, bottom: float, bx, by, byaw) -> np.ndarray:
    """Highest thing (above the floor, m) under each base footprint, read from the coarse map.

    bx, by, byaw: arrays, the base pose in the target frame."""
    k = np.linspace(-FOOTPRINT_HALF, FOOTPRINT_HALF, 6)
    gx, gy = np.meshgrid(k, k, indexing="ij")
    gx, gy = gx.reshape(-1), gy.reshape(-1)
    c, s = np.cos(byaw)[:, None], np.sin(byaw)[:, None]
    px = bx[:, None] + c * gx - s * gy
    py = by[:, None] + s * gx + c * gy
    pix = COARSE_WINDOW / RES
    u = np.floor(px / pix + RES / 2).astype(int)
    v = np.floor(py / pix + RES / 2).astype(int)
    inside = (u >= 0) & (u < RES) & (v >= 0) & (v < RES)
    h = np.where(inside, coarse[np.clip(u, 0, RES - 1), np.clip(v, 0, RES - 1)], -bottom)
    return (h.max(axis=1) + bottom).astype(np.float32)


def base_features(coarse: np.ndarray, scalars: np.ndarray, tcp, base) -> np.ndarray:
    """(n, N_BASE_FEATURES) features of candidate bases, everything in the target's frame.

    tcp: (3,) the tool point of the grasp in the target frame (z from the target's bottom);
    base: (n, 3) base poses (x, y, yaw) in the target frame. Rotation about the target turns
    the (x, y) pairs of columns 0-1, 2-3, 4-5, 6-7 (see rotate_base_features); the rest are
    invariant."""
    from treetamp.world import robot as R

    base = np.asarray(base, dtype=np.float64).reshape(-1, 3)
    bx, by, byaw = base[:, 0], base[:, 1], base[:, 2]
    bottom = float(scalars[3])
    c, s = np.cos(byaw), np.sin(byaw)
    sx, sy = RG.shoulder_of(bx, by, byaw, np)
    dx, dy = tcp[0] - sx, tcp[1] - sy
    dz = np.full_like(dx, tcp[2] + bottom - R.SHOULDER_Z)
    hd = np.hypot(dx, dy)
    bearing = np.arctan2(dy, dx) - byaw                             # tool point seen from the base
    foot = footprint_heights(coarse, bottom, bx, by, byaw)
    cols = [bx, by, c, s, sx, sy, dx, dy, hd, dz, np.sqrt(hd ** 2 + dz ** 2), np.cos(bearing),
            np.sin(bearing), foot, np.full_like(dx, tcp[0]), np.full_like(dx, tcp[1]),
            np.full_like(dx, tcp[2]), hd - 0.85]
    return np.stack(cols, axis=1).astype(np.float32)


def rotate_base_features(feats: np.ndarray, k: int) -> np.ndarray:
    """Features of the same candidates in the scene turned by k quarter turns about the target."""
    out = feats.copy()
    ang = k * math.pi / 2
    c, s = round(math.cos(ang)), round(math.sin(ang))
    for i, j in ((0, 1), (2, 3), (4, 5), (6, 7), (14, 15)):
        x, y = feats[..., i], feats[..., j]
        out[..., i], out[..., j] = c * x - s * y, s * x + c * y
    return out


# ---------------------------------------------------------------- per-direction map features
N_DIR_FEATURES = 8               # per direction, see direction_features


def _canonical(img: np.ndarray, di: int) -> np.ndarray:
    """The maps turned so that side direction di faces +u (direction index in DIRECTIONS)."""
    k = {1: 0, 3: 3, 2: 2, 4: 1}[di]                  # +x: as is; +y -> +x is a -90 deg turn; ...
    return np.rot90(img, k, axes=(-2, -1))


def _max(a: np.ndarray, default: float) -> float:
    return float(a.max()) if a.size else default


_CF = (np.arange(RES) + 0.5 - RES / 2) * (FINE_WINDOW / RES)       # pixel centres (m), fine
_CC = (np.arange(RES) + 0.5 - RES / 2) * (COARSE_WINDOW / RES)     # and coarse


def _span(c: np.ndarray, lo: float = -math.inf, hi: float = math.inf) -> slice:
    """The pixels with lo < c < hi, as a slice: c increases, so the mask of the comparisons
    is one run (the same pixels, ~20x cheaper than a boolean mask and np.ix_)."""
    return slice(int(np.searchsorted(c, lo, side="right")), int(np.searchsorted(c, hi, side="left")))


_HAND, _FING = _span(_CF, -0.11, 0.11), _span(_CF, -0.045, 0.045)
_CENTRE = _span(_CC, -(0.5 * COARSE_WINDOW / RES + 1e-9), 0.5 * COARSE_WINDOW / RES + 1e-9)
_BAND, _WIDE = _span(_CC, -0.3, 0.3), _span(_CC, -0.45, 0.45)
_AROUND = _span(_CF, -0.12, 0.12)


def direction_features(img: np.ndarray, scalars: np.ndarray) -> np.ndarray:
    """(5, N_DIR_FEATURES) summaries of the maps per direction, read off the images (so they turn
    with them): the hand's corridor, the fingers' corridor, the table edge, floor obstacles."""
    img = np.asarray(img, dtype=np.float32)
    fine, coarse = img[0], img[1]
    sx, sy, sz, bottom = (float(v) for v in scalars[:4])
    out = np.zeros((5, N_DIR_FEATURES), dtype=np.float32)
    cf, cc = _CF, _CC
    edges = []
    for di in (1, 2, 3, 4):
        half = (sx if di in (1, 2) else sy) / 2
        f = _canonical(fine, di)
        c = _canonical(coarse, di)
        ahead = _span(cf, half + 0.005, half + 0.16)
        near = _span(cf, half + 0.005, half + 0.06)
        out[di, 0] = _max(f[ahead, _HAND], -bottom)
        out[di, 1] = _max(f[ahead, _FING], -bottom)
        out[di, 2] = _max(f[near, _HAND], -bottom)
        row = c[:, _CENTRE].max(axis=1)                    # the centre column of the coarse map
        off = np.nonzero((cc > 0) & (row < -0.05))[0]
        edge = cc[off[0]] if len(off) else COARSE_WINDOW / 2
        edges.append(edge)
        out[di, 3] = edge
        out[di, 4] = _max(c[_span(cc, half, edge), _BAND], -bottom)
        out[di, 5] = _max(c[_span(cc, edge, edge + 1.1), _WIDE], -bottom) + bottom
        out[di, 6] = bottom
        out[di, 7] = scalars[4 + di]
    mid = RES // 2
    cen = fine[mid - 2:mid + 2, mid - 2:mid + 2]
    out[0, 0] = cen.max() - sz                            # something over the box (a shelf)
    out[0, 1] = fine[_AROUND, _AROUND].max() - sz
    out[0, 2] = cen.min() - sz
    out[0, 3] = min(edges)
    out[0, 4] = sorted(edges)[1]
    out[0, 5] = 0.0
    out[0, 6] = bottom
    out[0, 7] = scalars[4]
    return out


def rotate_reach(reach: np.ndarray, k: int) -> np.ndarray:
    """reach.reach_features (..., 5, N_REACH) of the scene turned by k quarter turns: the
    features are relative to each direction, so only the direction axis permutes."""
    return np.swapaxes(rotate_labels(np.swapaxes(reach, -1, -2), k), -1, -2)


def _n_reach() -> int:
    """Per-direction geometry the head sees after the map features: reach.target_reach_features
    then the base network's summary of the ring grid (reach.summarise)."""
    from treetamp.heuristics.reach import N_REACH, N_SUMMARY

    return N_REACH + N_SUMMARY


N_HEAD = N_SCALARS + 5 * N_DIR_FEATURES + 5 * _n_reach()
N_PER_DIRECTION = N_DIR_FEATURES + _n_reach()


def per_direction_split(head, cat, reshape):
    """(N, 5, N_PER_DIRECTION) of head inputs (N, N_HEAD): each direction's map and reach
    features side by side. `cat`/`reshape` are the array library's (NumPy or torch)."""
    n = head.shape[0]
    a = N_SCALARS + 5 * N_DIR_FEATURES
    return cat([reshape(head[:, N_SCALARS:a], (n, 5, N_DIR_FEATURES)),
                reshape(head[:, a:], (n, 5, _n_reach()))], 2)


def head_inputs(img: np.ndarray, scalars: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(N_HEAD,) what the direction head sees beside the CNN embedding: the scalars, the
    per-direction map features and the per-direction geometry `reach` (5, N_REACH + N_SUMMARY):
    reach.target_reach_features, then the base network's summary of the ring (reach.summarise)."""
    return np.concatenate([np.asarray(scalars, np.float32)[:N_SCALARS], direction_features(img, scalars).reshape(-1),
                           np.asarray(reach, np.float32).reshape(-1)])
