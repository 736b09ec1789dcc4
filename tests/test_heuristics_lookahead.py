"""The look ahead at a box's later placements when its grasp direction is chosen, and the
datagen family of scenes halfway through a plan."""
import math

import numpy as np
import pytest

from treetamp.heuristics.lookahead import later_surfaces, placing_odds, rank_directions, worth_looking
from treetamp.heuristics.midplan import midplan_scenes
from treetamp.heuristics.policy import LearnedPolicy
from treetamp.heuristics.scene_now import scene_now
from treetamp.search import RandomPolicy, search
from treetamp.search.interfaces import Decision
from treetamp.skeleton.types import StreamStep
from treetamp.streams.pick import DIRECTIONS, PickStreams
from treetamp.world.goals import surface_rect
from treetamp.world.placing import placement_from_seed, placements_from_seeds
from treetamp.world.scenario import Box, Region, SceneSpec, Table
from treetamp.world.sim import World
from treetamp.world.types import Placement

from .test_search_support import pick_runner, pick_skeleton

DIRS = Decision("discrete", tuple(DIRECTIONS))
STEP = StreamStep("sample-grasp-direction", ("box0",), ("#d0",))
LATER = (StreamStep("sample-grasp", ("box0", "#d0"), ("#g0",)),
         StreamStep("sample-place-pose", ("box0", "tray1"), ("#p0",)))


def test_rank_directions_weighs_only_the_likely_picks():
    picks = [(0.9, "+z"), (0.95, "+x"), (0.1, "-x"), (0.3, "+y")]
    odds = {"+z": 0.9, "+x": 0.2, "-x": 1.0, "+y": 1.0}
    assert [d for _, d in rank_directions(picks, odds, 0.2)] == ["+z", "+y", "+x", "-x"]
    assert [d for _, d in rank_directions(picks, {}, 0.2)] == ["+x", "+z", "+y", "-x"]
    # below the threshold the pick's own probability decides, whatever the odds
    low = [(0.02, "+z"), (0.01, "-x")]
    assert [d for _, d in rank_directions(low, {"+z": 0.02, "-x": 1.0}, 0.2)] == ["+z", "-x"]
    # the probabilities handed back are the pick's, not the products
    assert rank_directions(picks, odds, 0.2)[0] == (0.9, "+z")


def test_near_certain_directions_rank_as_equals():
    """Above SURE the fourth decimal decides nothing: the given order (the top grasp first) does,
    for the pick's probability and for the odds alike."""
    picks = [(0.9999, "+z"), (1.0, "+x"), (0.995, "-y")]
    assert [d for _, d in rank_directions(picks, {}, 0.2)] == ["+z", "+x", "-y"]
    assert not worth_looking(picks, 0.2)                        # the top grasp leads: no look ahead
    assert [d for _, d in rank_directions(picks, {"+z": 0.9991, "+x": 1.0}, 0.2)][0] == "+z"
    # below SURE the probabilities still rank, and the odds still weigh
    assert [d for _, d in rank_directions([(0.95, "+z"), (1.0, "+x")], {}, 0.2)] == ["+x", "+z"]
    assert worth_looking([(0.95, "+z"), (1.0, "+x")], 0.2)
    assert [d for _, d in rank_directions([(0.95, "+z"), (1.0, "+x")], {"+x": 0.5}, 0.2)] == ["+z", "+x"]


def test_the_odds_are_asked_only_where_they_could_change_the_first_choice():
    assert worth_looking([(0.9, "+x"), (0.95, "-y"), (0.1, "+z")], 0.2)
    assert not worth_looking([(0.99, "+z"), (0.99, "+x")], 0.2)        # the top grasp leads (ties: first)
    assert not worth_looking([(0.9, "+x"), (0.1, "-y"), (0.05, "+z")], 0.2)   # one likely pick
    assert worth_looking([(0.9, "+z"), (0.95, "+x")], 0.2)


def test_later_surfaces_stop_at_the_next_choice_of_a_grasp():
    steps = (StreamStep("sample-place-pose", ("box1", "tray1"), ("#p9",)),
             StreamStep("sample-place-pose", ("box0", "table1"), ("#p0",)),
             StreamStep("sample-place-pose", ("box0", "#s0"), ("#p1",)),      # not named yet
             StreamStep("sample-place-pose", ("box0", "tray1"), ("#p2",)),
             StreamStep("sample-grasp-direction", ("box0",), ("#d1",)),
             StreamStep("sample-place-pose", ("box0", "table2"), ("#p3",)))
    assert later_surfaces(steps, "box0", {"table1", "table2", "tray1"}) == ["table1", "tray1"]
    assert later_surfaces(steps, "box1", {"tray1"}) == ["tray1"]
    assert later_surfaces(steps, "box2", {"tray1"}) == []


def test_the_search_tells_a_policy_the_steps_after_the_one_it_asks_about():
    class Watching(RandomPolicy):
        def __init__(self):
            self.seen = []

        def look_ahead(self, steps):
            self.seen.append(steps)

    pol = Watching()
    sk = pick_skeleton()
    res = search([sk], pick_runner(), pol, np.random.default_rng(0))
    assert res.solved and pol.seen
    # the first question is the grasp direction: every later operator follows it
    assert pol.seen[0] == sk.operators[1:]


def _one_seed(spec, obj, surface, seed, size=None):
    """The placement stream's map as it was written for one seed (scalar maths), the
    reference the batched map must equal to the bit."""
    sx, sy, sz = size if size is not None else spec.box(obj).size
    table, (x0, y0, x1, y1) = surface_rect(spec, surface)
    s = np.clip(np.asarray(seed, dtype=float).reshape(-1)[:3], 0.0, 1.0)
    yaw = (2 * s[2] - 1) * math.pi
    c, n = abs(math.cos(yaw)), abs(math.sin(yaw))
    ex, ey = (c * sx + n * sy) / 2, (n * sx + c * sy) / 2
    if x1 - x0 < 2 * ex or y1 - y0 < 2 * ey:
        return None
    x = x0 + ex + s[0] * (x1 - x0 - 2 * ex)
    y = y0 + ey + s[1] * (y1 - y0 - 2 * ey)
    return (round(float(x), 5), round(float(y), 5), round(float(spec.support_top(table) + sz / 2), 5),
            round(float(yaw), 5))


def test_placements_from_seeds_equal_the_stream_map_to_the_bit(two_tables):
    rng = np.random.default_rng(3)
    seeds = np.vstack([rng.random((300, 3)), [[0, 0, 0], [1, 1, 1], [0.5, 0.5, 0.25], [0, 1, 0.75]]])
    for surface in ("table1", "table2", "tray1"):
        want = [_one_seed(two_tables.spec, "box0", surface, s) for s in seeds]
        assert placements_from_seeds(two_tables.spec, "box0", surface, seeds) == want
        assert [placement_from_seed(two_tables.spec, "box0", surface, s) for s in seeds] == want
    # a surface narrower than the box at some yaws gives None there, as the stream does
    big = (0.3, 0.05, 0.1)
    want = [_one_seed(two_tables.spec, "box0", "tray1", s, big) for s in seeds]
    assert None in want and placements_from_seeds(two_tables.spec, "box0", "tray1", seeds, big) == want


@pytest.fixture()
def two_tables():
    spec = SceneSpec("la", "test", (-1.2, 0.0, 0.0),
                     (Table("table1", (0.0, 0.0), (1.0, 0.8, 0.7)), Table("table2", (0.0, 1.6), (1.0, 0.8, 0.7))),
                     (), (Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12)),
                          Box("box1", "table2", (0.3, 1.35, 0.0), (0.05, 0.05, 0.12))),
                     "(On box0 tray1)", regions=(Region("tray1", "table2", (0.3, 1.25), (0.24, 0.24)),))
    with World(spec) as w:
        yield w


def test_scene_now_stands_a_box_not_yet_picked_at_a_later_placement(two_tables):
    place = Placement("box0", "tray1", 0.25, 1.2, 0.76, 0.5)
    spec = scene_now(two_tables, place)
    b = spec.box("box0")
    assert (b.on, b.pose) == ("table2", (0.25, 1.2, 0.5))
    assert spec.box("box1") == two_tables.spec.box("box1")
    assert scene_now(two_tables) is two_tables.spec


class QueueModels:
    """The pick's view gets `pick`; every later view (a spot of a placement) gets `place`."""

    def __init__(self, pick, place):
        self.out = [np.asarray(pick, float), np.asarray(place, float)]
        self.hands = []

    def summary(self, grid, reach):
        return np.zeros((1, 5, 6), np.float32)

    def direction_probs(self, images, scalars, reach, summary, hand_fits=None):
        self.hands.append(np.asarray(hand_fits)[0].tolist())
        p = self.out[0] if len(self.hands) == 1 else self.out[1]
        return p[None], np.zeros((1, 64), np.float32)


def test_a_grasp_that_cannot_set_the_box_down_goes_after_one_that_can(two_tables):
    # +z and +x pick alike (0.9, 0.95); at the tray the network gives +x 0.1, +z 0.9
    models = QueueModels([0.9, 0.95, 0.0, 0.0, 0.0], [0.9, 0.1, 0.0, 0.0, 0.0])
    pol = LearnedPolicy(two_tables, PickStreams(two_tables), models=models)
    rng = np.random.default_rng(0)
    assert str(pol.propose(STEP, DIRS, {}, [], rng)) == "+x"          # nothing later: the pick decides
    pol = LearnedPolicy(two_tables, PickStreams(two_tables), models=QueueModels(models.out[0], models.out[1]))
    pol.look_ahead(LATER)
    assert str(pol.propose(STEP, DIRS, {}, [], rng)) == "+z"
    # the spot's view stood the box in the tray, with the hand probed there
    views = [k for k in pol._views if k[0]]
    assert len(views) == 1
    spec = pol.scene(views[0][0][2])[1]
    _, (x0, y0, x1, y1) = surface_rect(spec, "tray1")
    b = spec.box("box0")
    assert b.on == "table2" and x0 <= b.pose[0] <= x1 and y0 <= b.pose[1] <= y1
    assert len(pol.models.hands) == 2 and pol.models.hands[1][0]
    odds = placing_odds(pol, "box0", ["tray1"])
    assert odds[0] == pytest.approx(0.9) and odds[1] == pytest.approx(0.1)


def test_midplan_scenes_are_reproducible_and_show_the_boxes_set_down_first():
    a = midplan_scenes(6, 11)
    assert [s.name for s in a] == [f"placed-11-{i:03d}" for i in range(6)]
    assert midplan_scenes(3, 11) == a[:3]                       # prefix-stable
    assert {s.family for s in a} == {"placed"}
    moved = 0
    for s in a:
        region_of = {r.name: r for r in s.regions}
        for b in s.boxes[:2]:
            for r in region_of.values():
                _, (x0, y0, x1, y1) = surface_rect(s, r.name)
                if b.on == r.on and x0 <= b.pose[0] <= x1 and y0 <= b.pose[1] <= y1:
                    moved += 1
    assert moved >= 4          # most scenes have a box set down in a region, listed first
