"""Rearrangement's rules on small hand-made cases: blame from what a failure names, the
skeleton tiers, axioms a goal never needs, placements, the scene the policy sees."""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from treetamp.engine.tiers import Tiers
from treetamp.search import RandomPolicy, SearchConfig, search
from treetamp.search.interfaces import Failure, Outcome

from .test_search_support import pick_runner, pick_skeleton


# ---------------------------------------------------------------- blame from culprits
class _InTheWay:
    """pick_runner, but every grasp of box1 fails naming boxB as the body in the way, and
    any step on boxB works."""

    def __init__(self) -> None:
        self.inner = pick_runner(good_direction=None)
        self.movable = frozenset({"box1", "boxB", "boxC"})

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def run(self, step, bindings, choice, state, rng):
        names = getattr(step, "inputs", None) or step.args
        if step.name == "sample-grasp" and names[0] == "box1":
            return Outcome(ok=False, deterministic=True, failure=Failure(
                "sample-grasp", "grasp-infeasible", ("box1",), "hand hits boxB", culprits=("boxB",)))
        if names and names[0] in ("boxB", "boxC") and step.name == "sample-grasp":
            return Outcome(ok=True, outputs={o: "g" for o in step.outputs}, state=state)
        return self.inner.run(step, bindings, choice, state, rng)


@pytest.mark.parametrize("guided", [True, False])
def test_a_body_named_in_a_failure_opens_the_skeleton_that_moves_it(guided):
    opened = []

    def source():
        for i, obj in enumerate(["box1", "boxC", "boxC", "boxC", "boxB"]):
            opened.append(obj)
            yield pick_skeleton(obj, index=i)

    cfg = SearchConfig(failure_guided=guided, max_iterations=60)
    res = search(source(), _InTheWay(), RandomPolicy(), np.random.default_rng(0), cfg)
    order = [b.branch.skeleton.actions[-1].args[0] for b in res.root.children]
    if guided:
        # boxB is blamed at the first failure: its skeleton is the second one opened,
        # before the three boxC ones that come earlier in the source's order.
        assert order[:2] == ["box1", "boxB"]
    else:
        assert order[1] == "boxC"


# ---------------------------------------------------------------- tiers
class _FakeSource:
    def __init__(self, name: str, n: int, targeted: int = 0) -> None:
        self.items = [f"{name}{i}" for i in range(n)]
        self.extra = [f"{name}-t{i}" for i in range(targeted)]
        self.asked: list[Counter] = []
        self._seen, self._actions, self.reports = set(), set(), []
        self.planner_calls = 0
        self.deadline = float("inf")
        self.seen = n

    def __next__(self):
        if not self.items:
            raise StopIteration
        return self.items.pop(0)

    def ready(self) -> int:
        return len(self.items)

    def targeted(self, blame):
        self.asked.append(Counter(blame))
        out, self.extra = self.extra, []
        return out


def test_the_last_tier_waits_for_blame_and_asks_about_it_first():
    small, large = _FakeSource("pick", 2), _FakeSource("move", 3, targeted=1)
    tiers = Tiers([small, large])
    assert [next(tiers), next(tiers)] == ["pick0", "pick1"]
    with pytest.raises(StopIteration):          # nothing blamed: the large space stays shut
        next(tiers)
    assert tiers.waiting and tiers.targeted(Counter()) == []    # no blame: still shut
    got = tiers.targeted(Counter({"box1": 2}))
    assert got == ["move-t0"] and large.asked == [Counter({"box1": 2})]
    assert list(tiers) == ["move0", "move1", "move2"]   # nothing of the large tier is lost


def test_tiers_without_the_blame_gate_hand_out_every_skeleton_in_order():
    tiers = Tiers([_FakeSource("a", 2), _FakeSource("b", 2)], need_blame=False)
    assert list(tiers) == ["a0", "a1", "b0", "b1"]


def test_blame_before_the_last_tier_is_asked_about_when_it_opens():
    small, large = _FakeSource("pick", 1), _FakeSource("move", 2, targeted=1)
    tiers = Tiers([small, large])
    assert tiers.targeted(Counter({"box1": 1})) == []        # the small tier is still active
    assert list(tiers) == ["pick0", "move-t0", "move0", "move1"]


# ---------------------------------------------------------------- axioms a goal never needs
def test_the_on_axiom_is_kept_only_for_goals_that_say_on():
    from treetamp.lang.ast import Atom
    from treetamp.tasks.robot import base_files as pick_files
    from treetamp.skeleton.goalform import needs_blind, used_axioms

    domain, _ = pick_files()
    assert [a.head.predicate.lower() for a in domain.axioms] == ["on"]
    held = used_axioms(domain, Atom("holding", ("box1",)))
    assert held.axioms == () and not needs_blind(held)       # LM-cut for pick problems
    on = used_axioms(domain, Atom("on", ("box1", "tray1")))
    assert on.axioms == domain.axioms


# ---------------------------------------------------------------- placements
SCENE = """name: two-tables
family: place
robot: {base: [-1.2, 0.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.0, 0.8, 0.7]}
  - {name: table2, center: [0.0, 1.8], size: [0.8, 0.6, 0.7]}
obstacles: []
boxes:
  - {name: box1, on: table1, pose: [-0.35, 0.0, 0.0], size: [0.05, 0.05, 0.12]}
  - {name: box2, on: table2, pose: [0.1, 1.7, 0.0], size: [0.06, 0.06, 0.1]}
regions:
  - {name: tray1, on: table2, center: [-0.1, 1.65], size: [0.2, 0.2]}
goal: (On box1 tray1)
"""


def _spec():
    from treetamp.world.scenario import load_scenario_text

    return load_scenario_text(SCENE, "two-tables.yaml")


def test_every_seed_puts_the_footprint_inside_the_surface():
    from treetamp.world.goals import on_problem
    from treetamp.world.placing import placement_from_seed

    spec = _spec()
    rng = np.random.default_rng(0)
    for seed in rng.random((200, 3)):
        x, y, z, yaw = placement_from_seed(spec, "box1", "tray1", seed)
        assert on_problem(spec, "box1", x, y, z - 0.06, yaw, "tray1") is None
    tiny = replace(spec, regions=(replace(spec.regions[0], size=(0.04, 0.2)),))
    assert placement_from_seed(tiny, "box1", "tray1", (0.5, 0.5, 0.5)) is None   # too narrow


def test_placement_scores_refuse_overlaps_and_prefer_the_border_of_a_region():
    from treetamp.heuristics.scene_now import placement_scores
    from treetamp.world.placing import placement_from_seed

    spec = _spec()
    seeds = np.array([[0.5, 0.5, 0.5], [0.0, 0.0, 0.5], [1.0, 1.0, 0.5]])
    s = placement_scores(spec, "box1", (0.05, 0.05, 0.12), "tray1", seeds)
    assert s[1] > s[0] and s[2] > s[0]              # a corner before the middle
    # box2 stands at (0.1, 1.7): the seed that puts box1 onto it scores 0 on table2.
    over = [sd for sd in np.random.default_rng(1).random((400, 3))
            if abs(placement_from_seed(spec, "box1", "table2", sd)[0] - 0.1) < 0.03
            and abs(placement_from_seed(spec, "box1", "table2", sd)[1] - 1.7) < 0.03]
    assert over and np.all(placement_scores(spec, "box1", (0.05, 0.05, 0.12), "table2", np.array(over)) == 0)


def test_the_place_stream_avoids_boxes_where_they_stand_now():
    from treetamp.streams.place import PlaceStreams
    from treetamp.world.sim import World
    from treetamp.engine.kinds import Failed
    from treetamp.world.types import Placement

    spec = _spec()
    world = World(spec)
    try:
        s = PlaceStreams(world)
        got = [s.placement("box1", "table2", seed) for seed in np.random.default_rng(2).random((60, 3))]
        ok = [g for g in got if isinstance(g, Placement)]
        bad = [g for g in got if isinstance(g, Failed)]
        assert ok and bad and all(g.reason == "occupied" for g in bad)
        assert any("of box2" in g.detail for g in bad)     # the failure names the box in the way
        # and names it, with its initial pose (the engine blames it if it still stands there
        # and most placements fail on it: search/blame.py)
        assert all(g.culprits == ("box2", "p-box2") for g in bad if "of box2" in g.detail)
        assert all(np.hypot(g.x - 0.1, g.y - 1.7) > 0.06 for g in ok)
        # box2 moved away: its old place is free now.
        world.box_poses["box2"] = (0.3, 1.9, world.box_poses["box2"][2], 0.0)
        world.sync()
        assert isinstance(s.placement("box1", "table2", _seed_at(spec, 0.1, 1.7)), Placement)
    finally:
        world.close()


def _seed_at(spec, x, y):
    from treetamp.world.placing import placement_from_seed

    for sd in np.random.default_rng(3).random((4000, 3)):
        px, py, _, _ = placement_from_seed(spec, "box1", "table2", sd)
        if abs(px - x) < 0.02 and abs(py - y) < 0.02:
            return sd
    raise AssertionError("no seed there")


def test_the_scene_the_policy_sees_has_the_boxes_where_they_are_now():
    from treetamp.heuristics.scene_now import scene_now
    from treetamp.world.sim import World
    from treetamp.world.types import Grasp, Direction, Placement

    spec = _spec()
    world = World(spec)
    try:
        assert scene_now(world) is spec                   # nothing moved: the spec itself
        world.box_poses["box2"] = (-0.3, 0.2, world.box_poses["box2"][2], 0.4)
        now = scene_now(world)
        b2 = now.box("box2")
        assert b2.on == "table1" and b2.pose == (-0.3, 0.2, 0.4)
        world.held = ("box1", Grasp("box1", Direction.PZ, ((0, 0, 0), (0, 0, 0, 1)), 0.1, 0.05))
        assert "box1" not in {b.name for b in scene_now(world).boxes}
        there = scene_now(world, Placement("box1", "tray1", -0.1, 1.65, 0.76, 0.0))
        assert there.box("box1").on == "table2" and there.box("box1").pose == (-0.1, 1.65, 0.0)
    finally:
        world.held = None
        world.close()


# ---------------------------------------------------------------- the final state
def test_a_box_left_floating_or_off_every_table_is_reported():
    from treetamp.world.goals import resting_problem

    spec = _spec()
    assert resting_problem(spec, "box1", -0.35, 0.0, 0.7) is None
    assert "floats" in resting_problem(spec, "box1", -0.35, 0.0, 0.73)
    assert "sunk" in resting_problem(spec, "box1", -0.35, 0.0, 0.69)
    assert "over no table" in resting_problem(spec, "box1", -0.35, 1.0, 0.3)


def test_an_arm_motion_bound_in_another_state_is_refused():
    from treetamp.engine.kinds import Failed
    from treetamp.streams.pick_map import pick_actions
    from treetamp.world.sim import World
    from treetamp.world.types import ArmConf, ArmTraj, Grasp, Direction

    world = World(_spec())
    try:
        act = pick_actions(world)
        elsewhere = tuple(v + 0.3 for v in world.arm)
        traj = ArmTraj((elsewhere, elsewhere), 0.0)
        got = act["pick"]("box1", "p-box1", Grasp("box1", Direction.PZ, ((0, 0, 0), (0, 0, 0, 1)), 0.1, 0.05),
                          None, ArmConf(elsewhere, elsewhere), traj)
        assert isinstance(got, Failed) and got.reason == "stale-motion" and world.held is None
    finally:
        world.close()


def test_targeted_questions_ask_for_each_blamed_fact_and_for_all_of_them_once():
    from types import SimpleNamespace

    from treetamp.engine.skeletons import SkeletonSource
    from treetamp.lang.ast import Atom

    fluents = frozenset({("atpose", "box1", "p-box1"), ("atpose", "box2", "p-box2"),
                         ("atpose", "box3", "p-box3"), ("handempty",)})
    pddl = SimpleNamespace(goal=Atom("holding", ("box0",)))
    src = SkeletonSource(None, pddl, (), fluents, 5, 40, 8, 10.0)
    asked = []
    import treetamp.engine.skeletons as S

    def question(domain, streams, p, obstructions):
        asked.append(tuple(sorted(o.fact for o in obstructions)))
        return SimpleNamespace(problem=p, domain=None, streams=None, renames={})
    src._ask = lambda p, k, max_ask=2000, domain=None, streams=None, **kw: SimpleNamespace(skeletons=[])
    src.problem = SimpleNamespace(domain=None, streams=None)
    orig, S.question = S.question, question
    try:
        # Objects alone (no obstructions): the facts made only of blamed objects.
        src.targeted(Counter({"box1": 2, "p-box1": 2}))
        assert asked == [(("atpose", "box1", "p-box1"),)]
        src.targeted(Counter({"box1": 2, "p-box1": 2, "box2": 1, "p-box2": 1}))
        assert asked[1:] == [(("atpose", "box2", "p-box2"),),
                             (("atpose", "box1", "p-box1"), ("atpose", "box2", "p-box2"))]
        src.targeted(Counter({"box1": 5, "p-box1": 5, "box2": 3, "p-box2": 3}))
        assert len(asked) == 3                    # nothing new blamed: nothing asked again
    finally:
        S.question = orig


def test_the_hand_probe_names_the_box_in_front_only_where_moving_it_could_help():
    from treetamp.streams.pick import PickStreams
    from treetamp.world.scenario import load_scenario, load_scenario_text
    from treetamp.world.sim import World
    from treetamp.engine.kinds import Failed
    from treetamp.world.types import Direction

    world = World(load_scenario("pocket-demo"))
    try:
        got = PickStreams(world).grasp("box0", Direction.NX)     # the open side, box1 in front
        assert isinstance(got, Failed) and got.culprits == ("box1", "p-box1")
    finally:
        world.close()
    far = load_scenario_text("""name: far
family: unreachable
robot: {base: [-2.0, 0.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [2.8, 2.8, 0.7]}
obstacles: []
boxes:
  - {name: box0, on: table1, pose: [0.0, 0.0, 0.0], size: [0.05, 0.05, 0.12]}
  - {name: box1, on: table1, pose: [-0.07, 0.0, 0.0], size: [0.05, 0.05, 0.12]}
goal: (Holding box0)
""", "far.yaml")
    world = World(far)
    try:
        got = PickStreams(world).grasp("box0", Direction.NX)
        # The hand hits box1, but 1.4 m inside the table no base reaches it anyway.
        assert isinstance(got, Failed) and "box1" in got.detail and got.culprits == ()
    finally:
        world.close()


def test_the_learned_policy_ranks_placements_without_room_for_the_hand_last():
    """box2 stands 10 cm beside tray1: holding box1 from the side, a placement at the tray's
    edge next to box2 leaves the hand in box2 for every base, so it comes after every
    placement where the hand fits (still offered: the policy never drops an option)."""
    from treetamp.heuristics.scene_now import placement_scores
    from treetamp.heuristics.placement_room import HAND_CHECKS, hand_hits, room_first
    from treetamp.world.types import Placement
    from treetamp.planner import make_policy
    from treetamp.streams.grasps import make_grasp
    from treetamp.streams.place import PlaceStreams
    from treetamp.world.placing import placement_from_seed
    from treetamp.world.sim import World
    from treetamp.world.types import Direction

    spec = _spec()
    world = World(spec)
    try:
        streams = PlaceStreams(world)
        policy = make_policy("learned", world, streams)
        seeds = np.random.default_rng(5).random((HAND_CHECKS, 3))     # every one checked
        found = False
        for d in (Direction.PX, Direction.NX, Direction.PY, Direction.NY):
            world.held = ("box1", make_grasp("box1", d, (0.05, 0.05, 0.12)))
            score = placement_scores(spec, "box1", (0.05, 0.05, 0.12), "tray1", seeds)
            order = np.argsort(-score, kind="stable")
            ranked = room_first(world, policy.streams, policy.floor, "box1", "tray1", seeds, order, score)
            assert len(ranked) == len(seeds)                      # nothing dropped
            hits = [hand_hits(policy.streams, "box1", world.held[1],
                              Placement("box1", "tray1", *placement_from_seed(spec, "box1", "tray1", s)))
                    for s in ranked]
            pos = [score[int(np.flatnonzero((seeds == s).all(axis=1))[0])] > 0 for s in ranked]
            ok = [i for i, (h, p) in enumerate(zip(hits, pos)) if p and not h]
            bad = [i for i, (h, p) in enumerate(zip(hits, pos)) if p and h]
            if ok and bad:
                found = True
                assert max(ok) < min(bad)
                # the hand hits where box2 is: the placements next to it, at the tray's +x side
                xs = [placement_from_seed(spec, "box1", "tray1", ranked[i])[0] for i in bad]
                assert min(xs) > -0.1
        assert found, "no side grasp put the hand into box2"
    finally:
        world.held = None
        world.close()


def test_the_room_ranking_checks_a_seed_only_when_the_walk_reaches_it():
    """RoomFirst gives room_first's eager order (positives with room, then the checked ones
    without, then zero scores; past HAND_CHECKS nothing is checked), checking lazily."""
    from treetamp.heuristics.placement_room import HAND_CHECKS, RoomFirst

    n = HAND_CHECKS + 6
    seeds = np.arange(n * 3, dtype=float).reshape(n, 3)
    score = np.array([0.0 if i % 7 == 3 else 1.0 - i / n for i in range(n)])
    order = list(np.argsort(-score, kind="stable"))
    no_room = {1, 2, 5, HAND_CHECKS + 2}         # the last lies past the checks: never looked at
    asked = []

    def check(i):
        asked.append(i)
        return i in no_room

    ranked = RoomFirst(check, seeds, order, score)
    assert np.array_equal(ranked[0], seeds[0]) and asked == [0]
    positive = [i for i in order if score[i] > 0]
    checked = positive[:HAND_CHECKS]
    want = ([i for i in positive if not (i in no_room and i in checked)]
            + [i for i in checked if i in no_room] + [i for i in order if score[i] <= 0])
    assert [int(s[0] // 3) for s in ranked] == want and len(ranked) == n
    assert sorted(asked) == sorted(checked)
    assert [int(s[0] // 3) for s in ranked[-3:]] == want[-3:]


def test_the_room_round_a_placement_is_the_nearest_gap_however_the_boxes_stand():
    """scene_now.rooms (every seed against every box at once) equals geometry.gap's
    minimum to the bit, touching and overlapping boxes included."""
    from treetamp.heuristics.scene_now import rooms
    from treetamp.world.geometry import Solid, gap

    rng = np.random.default_rng(7)
    for _ in range(60):
        mes = [Solid("me", *rng.uniform(-0.5, 0.5, 2), rng.uniform(-3, 3), *rng.uniform(0.01, 0.06, 2), 0, 0)
               for _ in range(int(rng.integers(0, 6)))]
        others = [Solid(f"o{i}", *rng.uniform(-0.6, 0.6, 2), rng.uniform(-3, 3), *rng.uniform(0.01, 0.1, 2), 0, 0)
                  for i in range(int(rng.integers(0, 25)))]
        want = [min((gap(me, o) for o in others), default=1.0) for me in mes]
        assert rooms(mes, others).tolist() == want
    a = Solid("a", 0.0, 0.0, 0.0, 0.05, 0.05, 0, 0)
    assert rooms([a], [Solid("b", 0.1, 0.0, 0.0, 0.05, 0.05, 0, 0)]).tolist() == [0.0]     # touching
    assert rooms([a], [Solid("b", 0.3, 0.0, 0.0, 0.05, 0.05, 0, 0)]).tolist() == [gap(a, Solid("b", 0.3, 0.0, 0.0, 0.05, 0.05, 0, 0))]


GAP_SCENE = """name: two-tables-close
family: place
robot: {base: [-1.8, -1.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [2.2, 0.8, 0.7]}
  - {name: table2, center: [0.0, 0.75], size: [2.2, 0.6, 0.7]}
obstacles: []
boxes:
  - {name: box1, on: table1, pose: [-0.35, 0.0, 0.0], size: [0.05, 0.05, 0.12]}
regions: []
goal: (Holding box1)
"""


def test_a_spot_set_aside_with_no_base_clear_of_the_tables_goes_last():
    """table2 stands 15 cm beyond table1's +y edge, both 2.2 m long: no base fits between
    them and the reach ring round a spot at that edge ends before the tables do, so it has no
    base clear of the tables; a spot at the -y edge (open floor) has."""
    from treetamp.planner import make_policy
    from treetamp.streams.grasps import make_grasp
    from treetamp.streams.place import PlaceStreams
    from treetamp.world.placing import placement_from_seed
    from treetamp.world.scenario import load_scenario_text
    from treetamp.world.sim import World
    from treetamp.heuristics.placement_room import base_room
    from treetamp.world.types import Direction, Placement

    spec = load_scenario_text(GAP_SCENE, "gap.yaml")
    world = World(spec)
    try:
        policy = make_policy("learned", world, PlaceStreams(world))
        world.held = ("box1", make_grasp("box1", Direction.PZ, (0.05, 0.05, 0.12)))
        seeds = np.random.default_rng(2).random((400, 3))
        ys = np.array([placement_from_seed(spec, "box1", "table1", s)[1] for s in seeds])
        xs = np.array([placement_from_seed(spec, "box1", "table1", s)[0] for s in seeds])
        mid = np.abs(xs) < 0.2
        near_gap = seeds[(ys > 0.33) & mid][:5]
        open_side = seeds[(ys < -0.33) & mid][:5]
        assert len(near_gap) and len(open_side)
        def room(s):
            place = Placement("box1", "table1", *placement_from_seed(spec, "box1", "table1", s))
            return base_room(policy.streams, policy.floor, "box1", world.held[1], place)

        assert not any(room(s) for s in near_gap)
        assert all(room(s) for s in open_side)
    finally:
        world.held = None
        world.close()


def test_a_hand_at_the_edge_of_its_reach_backs_out_by_less():
    # A top-down hand where the full back-out (APPROACH, 10 cm up) is out of reach but LIFT
    # (5 cm, how high a box comes in from) is not: the arm still gets out and stows.
    from treetamp.streams.grasps import APPROACH
    from treetamp.streams.pick import LIFT
    from treetamp.streams.place import PlaceStreams
    from treetamp.engine.kinds import Failed
    from treetamp.world.sim import World, base_matrix
    from treetamp.world.types import ArmTraj

    world = World(_spec())
    try:
        s = PlaceStreams(world)
        base = (-2.0, -2.0, 0.0)                   # open floor, away from the tables
        world.apply_base(base)
        sx, sy = s.shoulder_xy(base)
        inv = np.linalg.inv(base_matrix(base))
        rng = np.random.default_rng(0)
        top = np.diag([1.0, -1.0, -1.0, 1.0])      # tool z pointing down

        def ik(r, z):
            t = top.copy()
            t[:3, 3] = (sx + r, sy, z)
            return world.ik.solve(inv @ t, rng, restarts=30)

        found = None
        for r in (0.55, 0.6, 0.65):
            for z in np.arange(0.7, 1.3, 0.01):
                q = ik(r, z)
                if q is not None and ik(r, z + LIFT) is not None and ik(r, z + APPROACH) is None:
                    found = q
                    break
            if found is not None:
                break
        assert found is not None, "no pose at the edge of the reach"
        world.apply_arm(found.q)
        got = s.stow(base, np.random.default_rng(1))
        assert isinstance(got, ArmTraj), got
        assert not isinstance(got, Failed)
    finally:
        world.close()
