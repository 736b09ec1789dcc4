"""The pick-domain streams of DESIGN §6, bound to one World.

Every method returns a value or the engine's `Failed` (reason code, detail text; never
raises for a geometric outcome), counts its call in world.counters, and takes randomness
only from the generator it is given. Outcomes come from real pybullet checks in the world.
The world's logical state is never changed here (the search applies actions), and
the simulator is put back at that state after every call.
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pybullet as p

from treetamp.engine.kinds import Failed
from treetamp.streams import grasps as G
from treetamp.streams import ring as RG
from treetamp.streams.ring import MAX_REACH
from treetamp.world import robot as R
from treetamp.world.floor import plan_base_path
from treetamp.world.goals import initial_pose_name, table_under
from treetamp.world.motion import (ARM_RES, BASE_RES, base_diff, edge_free, plain_diff, rrt_connect, shortcut,
                                   via_path)
from treetamp.world.sim import World, base_matrix, pose_matrix, release_opening
from treetamp.world.types import (DIRECTIONS, ArmConf, ArmTraj, BaseConf, BaseTraj, Direction, Grasp,
                                  Placement, angle_diff, base_distance, joint_distance)

__all__ = ["DIRECTIONS", "ArmConf", "ArmTraj", "BaseConf", "BaseTraj", "Direction", "Failed", "Grasp",
           "PickStreams", "Placement", "stream_method"]

POS_TOL = 0.005                      # m: the grasp pose must be reached this closely
ROT_TOL = math.radians(2.0)
IK_RESTARTS = 12
LIFT = 0.05                          # m: a box is set down from this high, and lifted as much


def stream_method(name: str):
    """Count the call, put the simulator back after it, and turn an unexpected exception
    into the stream's failure "error": the streams are called outside any engine runner
    too (labels, datagen, benchmarks), and a bug must cost one sample there, not the run."""
    def wrap(fn):
        @functools.wraps(fn)
        def inner(self: "PickStreams", *args, **kwargs):
            self.world.counters.count(name)
            try:
                return fn(self, *args, **kwargs)
            except Exception as exc:           # noqa: BLE001 - see above
                return Failed("error", f"{type(exc).__name__}: {exc}")
            finally:
                self.world.sync()
        return inner
    return wrap


def _wrap(yaw: float) -> float:
    return angle_diff(yaw, 0.0)


class PickStreams:
    def __init__(self, world: World) -> None:
        self.world = world
        self.cc = world.collision

    # ------------------------------------------------------------ helpers
    def _obj_size(self, obj: str):
        if self.world.kinds.get(obj) != "box":
            raise KeyError(f"{obj!r} is not a movable box")
        return self.world.sizes[obj]

    def object_matrix(self, obj: str, pose=None) -> np.ndarray:
        """Where the box is for this stream: at a Placement while it is carried there, else
        where it stands now (at this node of the plan: earlier moves included). Carried to
        its initial pose `p-BOX` (a goal (AtPose BOX p-BOX) puts it back), the box goes
        where the scene put it."""
        if self.placing(obj) and isinstance(pose, str) and pose == initial_pose_name(obj):
            pose = self.initial_placement(obj)
        if isinstance(pose, Placement) and self.placing(obj):
            m = base_matrix((pose.x, pose.y, pose.yaw))
            m[2, 3] = pose.z
            return m
        return self.world.object_matrix(obj)

    def initial_placement(self, obj: str) -> Placement:
        """The box's pose in the scene file (the World's, centre height included)."""
        b = self.world.spec.box(obj)
        return Placement(obj, b.on, b.pose[0], b.pose[1], self.world.spec.bottom(b) + b.size[2] / 2,
                         b.pose[2])

    def grasp_matrix(self, obj: str, grasp: Grasp, pose=None) -> np.ndarray:
        """World pose of the tool point at the grasp (of the box at `pose`, see object_matrix)."""
        return self.object_matrix(obj, pose) @ pose_matrix(*grasp.pose)

    def placing(self, obj: str) -> bool:
        return self.world.held is not None and self.world.held[0] == obj

    def fingers(self) -> float:
        """The finger opening to check the arm with: closed on a held box, else open."""
        return self.world.fingers if self.world.held is not None else R.FINGER_OPEN

    @staticmethod
    def pregrasp_matrix(tcp: np.ndarray, approach: float) -> np.ndarray:
        back = np.eye(4)
        back[2, 3] = -approach
        return tcp @ back

    def shoulder_xy(self, base) -> tuple[float, float]:
        return RG.shoulder_of(*base)

    # ------------------------------------------------------------ sample-grasp-direction
    @stream_method("sample-grasp-direction")
    def grasp_direction(self, obj: str, direction) -> Direction | Failed:
        """The policy's direction, if the box's shape allows it at all (cheap)."""
        try:
            d = Direction(str(direction))
        except ValueError:
            return Failed("grasp-infeasible",
                          f"unknown direction {direction!r} (one of {', '.join(map(str, DIRECTIONS))})")
        why = G.infeasible_reason(d, self._obj_size(obj))
        if why:
            return Failed("grasp-infeasible", f"{obj} {d}: {why}")
        return d

    # ------------------------------------------------------------ sample-grasp
    @stream_method("sample-grasp")
    def grasp(self, obj: str, direction) -> Grasp | Failed:
        """The grasp for a direction, if a free-floating hand fits there and at its pre-grasp.

        A failure names the body the hand hits as in the way (`Failed.culprits`: the body and
        its initial pose's object, as the problem names them), so the engine's blame asks for
        skeletons that move it first. The hand probe depends on no sample, so what it hits
        closes that side for every base; the engine blames it once every side failed
        (search/blame.py). Placements and IK name what they hit too, and the engine blames it
        only when most samples fail on it: blamed from single samples, bystander boxes next
        to an unreachable target opened 52 futile set-aside skeletons in one trial
        (unreachable-0-014), and placements next to a box made skeletons that move it open
        first in a rearrange one."""
        d = Direction(str(direction))
        size = self._obj_size(obj)
        failure = Failed("grasp-infeasible", f"{obj} {d}: {G.infeasible_reason(d, size)}")
        body = ""                                     # what the hand hit in that failure
        for choice in range(len(G.finger_axes(d, size))):     # from the top: either finger axis
            g = G.make_grasp(obj, d, size, choice)
            tcp = self.grasp_matrix(obj, g)
            body = self.cc.gripper_check(tcp, ignore=(obj,)) or ""
            if body:
                failure = Failed("grasp-infeasible", f"hand at the {d} grasp of {obj} hits {body}")
                continue
            body = self.cc.gripper_check(self.pregrasp_matrix(tcp, g.approach)) or ""
            if body:
                failure = Failed("grasp-infeasible", f"hand at the {d} pre-grasp of {obj} hits {body}")
                continue
            return g
        # Out of the arm's reach from the floor anyway, moving what the hand hits would not
        # help, so nothing is named as in the way (an unreachable target's neighbour).
        if body and self.floor_reachable(obj, g):
            return Failed(failure.reason, failure.detail, culprits=(body, initial_pose_name(body)))
        return failure

    def floor_reachable(self, obj: str, grasp: Grasp) -> bool:
        """Whether a shoulder within reach of the grasp could stand over the floor: the tool
        point is no farther inside its table than the ring's outer radius."""
        ring = self.ring(obj, grasp)
        if ring is None:
            return False
        tcp = self.grasp_matrix(obj, grasp)
        x, y = tcp[0, 3], tcp[1, 3]
        t = table_under(self.world.spec, x, y)
        return t is None or min(t.size[0] / 2 - abs(x - t.center[0]),
                                t.size[1] / 2 - abs(y - t.center[1])) <= ring[1]

    # ------------------------------------------------------------ sample-base-position
    def ring(self, obj: str, grasp: Grasp, pose=None) -> RG.Ring | None:
        """(r_min, r_max, centre angle, angle spread) of shoulder positions around the tool
        point at the grasp (streams/ring.py), or None when no base height lets the arm reach it."""
        tcp = self.grasp_matrix(obj, grasp, pose)
        n = None if grasp.direction is Direction.PZ else -tcp[:3, 2]    # horizontal face normal
        return RG.ring(tcp[2, 3] - R.SHOULDER_Z, n)

    def base_from_seed(self, obj: str, grasp: Grasp, seed, pose=None) -> BaseConf | None:
        ring = self.ring(obj, grasp, pose)
        if ring is None:
            return None
        s = np.clip(np.asarray(seed, dtype=float).reshape(-1)[:3], 0.0, 1.0)
        tcp = self.grasp_matrix(obj, grasp, pose)
        x, y, yaw = RG.base_from_seed(tcp[0, 3], tcp[1, 3], ring, s[0], s[1], s[2])
        return BaseConf(round(x, 6), round(y, 6), round(yaw, 6))

    @stream_method("sample-base-position")
    def base_position(self, obj: str, grasp: Grasp, seed, pose=None) -> BaseConf | Failed:
        """Map a seed in [0,1]^3 to (radius, angle, yaw) in the reachable ring; reject collisions."""
        q = self.base_from_seed(obj, grasp, seed, pose)
        if q is None:
            return Failed("out-of-reach", f"tool point of {grasp} is out of the arm's height range")
        hit = self.base_hit(q)
        if hit:
            return Failed("base-collision", f"base at {q} hits {hit}")
        return q

    def base_hit(self, q: BaseConf) -> str | None:
        return self.cc.base_check(q.as_tuple())

    # ------------------------------------------------------------ plan-free-motion
    def _scene_bounds(self, *confs: BaseConf) -> tuple[np.ndarray, np.ndarray]:
        xs, ys = [c.x for c in confs], [c.y for c in confs]
        for name, kind in self.world.kinds.items():
            if kind in ("table", "obstacle", "box"):
                lo, hi = p.getAABB(self.world.bodies[name], physicsClientId=self.world.cid)
                xs += [lo[0], hi[0]]
                ys += [lo[1], hi[1]]
        pad = 0.8
        return (np.array([min(xs) - pad, min(ys) - pad, -math.pi]),
                np.array([max(xs) + pad, max(ys) + pad, math.pi]))

    @stream_method("plan-free-motion")
    def plan_free_motion(self, q_from: BaseConf, q_to: BaseConf, rng: np.random.Generator
                         ) -> BaseTraj | Failed:
        """Base path on the floor with the arm as it is (tucked): straight if free, else the
        exact planar path (world/planar.py), either checked once in the simulator point by
        point; RRT-Connect where the plane has no answer or the simulator disagrees."""
        return self.base_path(q_from, q_to, self.world.arm, rng)

    def base_path(self, q_from: BaseConf, q_to: BaseConf, arm, rng: np.random.Generator
                  ) -> BaseTraj | Failed:
        """plan-free-motion's path with the arm (and what it holds) at `arm`."""
        for label, q in (("start", q_from), ("goal", q_to)):
            hit = self.cc.check(q.as_tuple(), arm, self_check=False)
            if hit:
                return Failed("base-collision", f"{label} {q} hits {hit}")
        a, b = np.array(q_from.as_tuple()), np.array(q_to.as_tuple())
        free = lambda c: self.cc.check(tuple(c), arm, self_check=False) is None   # noqa: E731
        path = plan_base_path(self.world, a, b, arm, free, base_diff, BASE_RES)
        if path is None:
            lo, hi = self._scene_bounds(q_from, q_to)
            path = rrt_connect(a, b, lambda: rng.uniform(lo, hi), free, base_diff, BASE_RES,
                               step_size=10.0, rng=rng, max_iterations=600)
            if path is None:
                return Failed("motion-failed", f"RRT-Connect gave up between {q_from} and {q_to}")
            path = shortcut(path, free, base_diff, BASE_RES, rng)
        confs = tuple(BaseConf(float(c[0]), float(c[1]), _wrap(float(c[2]))) for c in path)
        confs = (q_from,) + confs[1:-1] + (q_to,)
        length = sum(base_distance(u, v) for u, v in zip(confs, confs[1:]))
        return BaseTraj(confs, length)

    # ------------------------------------------------------------ inverse-kinematics
    def _verify(self, target: np.ndarray) -> bool:
        """The simulator's own FK at the current joints reaches the target pose."""
        sim = self.world.tcp_pose_sim()
        pos = float(np.linalg.norm(sim[:3, 3] - target[:3, 3]))
        cos = (np.trace(sim[:3, :3].T @ target[:3, :3]) - 1) / 2
        return pos <= POS_TOL and math.acos(max(-1.0, min(1.0, cos))) <= ROT_TOL

    @stream_method("inverse-kinematics")
    def inverse_kinematics(self, obj: str, grasp: Grasp, q: BaseConf, rng: np.random.Generator,
                           pose=None) -> ArmConf | Failed:
        """Grasp and pre-grasp joints: within limits, pose verified, collision-free (the target
        is ignored at the grasp and along the approach), and a free straight approach.

        Placing (the box in the hand, `pose` its Placement): the joints that set the box down
        there, and a "pre-grasp" LIFT above them, the held box checked at both and between."""
        w = self.world
        w.counters.ik_calls += 1
        base = q.as_tuple()
        tcp = self.grasp_matrix(obj, grasp, pose)
        if self.placing(obj):
            pre = tcp.copy()
            pre[2, 3] += LIFT
        else:
            pre = self.pregrasp_matrix(tcp, grasp.approach)
        fingers = self.fingers()
        sx, sy = self.shoulder_xy(base)
        dist = math.dist((sx, sy, R.SHOULDER_Z), tuple(tcp[:3, 3]))
        if dist > MAX_REACH:
            return Failed("out-of-reach",
                          f"{grasp} is {dist:.2f} m from the shoulder (max {MAX_REACH} m)")
        inv_base = np.linalg.inv(base_matrix(base))
        t_grasp, t_pre = inv_base @ tcp, inv_base @ pre
        ik = w.ik
        solved = 0
        hits: dict[str, int] = {}
        alone: dict[str, int] = {}          # boxes that alone stood in a solution's way
        before = ik.solves
        try:
            for res in self._solutions(ik, t_grasp, base, obj, fingers, rng):
                solved += 1
                hit = self.cc.check(base, res.q, ignore=(obj,), fingers=fingers)
                if hit is None and self.placing(obj):
                    # The hand must be able to let go there: the fingers open a little.
                    hit = self.cc.check(base, res.q, ignore=(obj,), fingers=release_opening(grasp))
                if hit is None and not self._verify(tcp):
                    hit = "pose check (pybullet FK disagrees)"
                if hit:
                    hits[hit] = hits.get(hit, 0) + 1
                    body = hit.split(" (")[0]
                    if w.kinds.get(body) == "box" and self.cc.check(
                            base, res.q, ignore=(obj, body), fingers=fingers) is None:
                        alone[body] = alone.get(body, 0) + 1
                    continue
                pre_res = ik.solve_once(t_pre, res.q)
                if pre_res is None:
                    hits["no pre-grasp near the grasp"] = hits.get("no pre-grasp near the grasp", 0) + 1
                    continue
                hit = self.cc.check(base, pre_res.q, fingers=fingers)
                if hit is None and not self._verify(pre):
                    hit = "pre-grasp pose check"
                if hit is None:
                    free = lambda c: self.cc.check(base, tuple(c), ignore=(obj,), fingers=fingers) is None  # noqa: E731
                    if not edge_free(np.array(pre_res.q), np.array(res.q), free, plain_diff, ARM_RES):
                        hit = "approach path"
                if hit:
                    hits["pre-grasp: " + hit] = hits.get("pre-grasp: " + hit, 0) + 1
                    continue
                return ArmConf(res.q, pre_res.q)
        finally:
            w.counters.ik_solves += ik.solves - before
        if not solved:
            return Failed("ik-unreachable",
                          f"no joint solution for {grasp} from {q} ({IK_RESTARTS + 2} starts)")
        worst = max(hits, key=hits.get)
        # A box that alone was in the way of a solution is named (the engine blames it when
        # most bases fail on it); never next to a target no base on the floor reaches.
        named = ()
        if alone and (self.placing(obj) or self.floor_reachable(obj, grasp)):
            box = max(alone, key=alone.get)
            named = (box, initial_pose_name(box))
        return Failed("collision", f"{solved} solution(s), all in collision; most often with {worst}",
                      culprits=named)

    def _solutions(self, ik, target, base, obj: str, fingers: float, rng):
        """IK solutions from the restarts; after one that collides, the free ones round its
        self-motion first (ik.self_motion). sorting20-0-005: most IK failures were 5-9
        solutions, all with the elbow in the table edge under the strip."""
        return ik.solutions(target, rng, first=(R.READY, tuple(self.world.arm)), restarts=IK_RESTARTS,
                            collides=lambda q: self.cc.check(base, q, ignore=(obj,), fingers=fingers) is not None)

    # ------------------------------------------------------------ arm motion
    @stream_method("plan-arm-motion")
    def plan_arm_motion(self, q: BaseConf, arm_conf: ArmConf, rng: np.random.Generator
                        ) -> ArmTraj | Failed:
        """Current arm -> pre-grasp (straight if free, else through a lifted or the ready
        posture, else RRT-Connect) -> grasp (straight)."""
        return self.arm_path(q.as_tuple(), self.world.arm, arm_conf, rng)

    def arm_path(self, base, start, arm_conf: ArmConf, rng: np.random.Generator,
                 fingers: float | None = None) -> ArmTraj | Failed:
        """plan-arm-motion's path from `start` (the held box, if any, checked along it)."""
        start = np.array(start)
        pre, goal = np.array(arm_conf.pregrasp), np.array(arm_conf.joints)
        lo, hi = np.array(self.world.model.lower), np.array(self.world.model.upper)
        fingers = self.fingers() if fingers is None else fingers
        free = lambda c: self.cc.check(base, tuple(c), fingers=fingers) is None   # noqa: E731
        hit = self.cc.check(base, tuple(start), fingers=fingers)
        if hit:
            return Failed("collision", f"start configuration hits {hit}")
        # From the tucked arm the straight line to a pre-grasp failed in 27 of 32 generated
        # queries (the folded links sweep through the base or the table edge;
        # benchmarks/bench_motion.py); lifting the arm over the base first at its current
        # heading, or going through the ready posture, served 24 of those 27: medians of
        # 5-9 ms against 16-24 ms for straight-else-RRT-Connect on the same checker.
        up = np.array([start[0], -0.3, 0.0, -2.0, 0.0, 1.8, 0.785])
        if edge_free(start, pre, free, plain_diff, ARM_RES):
            path = [start, pre]
        elif (path := via_path(start, pre, (up, np.array(R.READY)), free, plain_diff, ARM_RES)) is None:
            path = rrt_connect(start, pre, lambda: rng.uniform(lo, hi), free, plain_diff, ARM_RES,
                               step_size=6.0, rng=rng, max_iterations=300)
            if path is None:
                return Failed("motion-failed", "RRT-Connect gave up reaching the pre-grasp")
            path = shortcut(path, free, plain_diff, ARM_RES, rng)
        path = [tuple(float(v) for v in c) for c in path] + [tuple(arm_conf.joints)]
        length = sum(joint_distance(a, b) for a, b in zip(path, path[1:]))
        return ArmTraj(tuple(path), length)

    # ------------------------------------------------------------ whole-chain probe
    def direction_feasible(self, obj: str, direction, rng: np.random.Generator, bases: int = 12
                           ) -> tuple[bool, Failed | ArmConf]:
        """Whether some base reaches a collision-free grasp from this direction (tests, labels)."""
        d = self.grasp_direction(obj, direction)
        if isinstance(d, Failed):
            return False, d
        g = self.grasp(obj, d)
        if isinstance(g, Failed):
            return False, g
        last: Failed | None = None
        for _ in range(bases):
            q = self.base_position(obj, g, rng.uniform(0, 1, 3))
            if isinstance(q, Failed):
                last = q
                continue
            a = self.inverse_kinematics(obj, g, q, rng)
            if isinstance(a, Failed):
                last = a
                continue
            return True, a
        return False, last if last is not None else Failed("out-of-reach", "no base tried")
