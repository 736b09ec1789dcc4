"""LearnedPolicy: ordering, pruning that never removes the last option, best-first bases."""
import numpy as np
import pytest

from treetamp.heuristics.policy import LearnedPolicy
from treetamp.search.interfaces import Decision
from treetamp.skeleton.types import StreamStep
from treetamp.streams.pick import DIRECTIONS, PickStreams
from treetamp.world.scenario import Box, SceneSpec, Table
from treetamp.world.sim import World

DIRS = Decision("discrete", tuple(DIRECTIONS))
STEP = StreamStep("sample-grasp-direction", ("box0",), ("#d0",))
BASE = Decision("continuous", dim=3)
BSTEP = StreamStep("sample-base-position", ("box0", "p-box0", "#d0", "#g0"), ("#q0",))


class FakeModels:
    """Direction probabilities fixed; base score = 1 - seed[0] (near the target is better)."""

    def __init__(self, probs):
        self.probs = np.asarray(probs, dtype=np.float64)

    def summary(self, grid, reach):
        assert grid.shape[:2] == (1, 5) and reach.shape[:2] == (1, 5)
        return np.zeros((1, 5, 6), np.float32)

    def direction_probs(self, images, scalars, reach, summary, hand_fits=None):
        return self.probs[None], np.zeros((1, 64), np.float32)

    def base_probs(self, direction, feats):
        return 1.0 - self._seeds[:, 0]


@pytest.fixture()
def world():
    spec = SceneSpec("p", "test", (-1.5, 0.0, 0.0), (Table("table1", (0.0, 0.0), (1.0, 0.8, 0.7)),), (),
                     (Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12)),), "(Holding box0)")
    with World(spec) as w:
        yield w


def _policy(world, probs, threshold=0.2):
    pol = LearnedPolicy(world, PickStreams(world), models=FakeModels(probs), threshold=threshold)
    return pol


def test_order_and_prune_never_the_last(world):
    pol = _policy(world, [0.9, 0.05, 0.6, 0.01, 0.3])
    rng = np.random.default_rng(0)
    tried = []
    got = []
    while True:
        c = pol.propose(STEP, DIRS, {}, tried, rng)
        if c is None:
            break
        got.append(str(c))
        tried.append(c)
    assert got == ["+z", "-x", "-y"]            # best first; +x (0.05) and +y (0.01) pruned
    # the search defers the node; fallback hands out the pruned ones, best first
    assert str(pol.fallback(STEP, DIRS, {}, tried, rng)) == "+x"
    tried.append(pol.fallback(STEP, DIRS, {}, tried, rng))
    assert str(pol.fallback(STEP, DIRS, {}, tried, rng)) == "+y"
    tried.append(pol.fallback(STEP, DIRS, {}, tried, rng))
    assert pol.fallback(STEP, DIRS, {}, tried, rng) is None
    assert pol.propose(STEP, DIRS, {}, tried, rng) is None


def test_all_below_threshold_still_proposes_one(world):
    pol = _policy(world, [0.0, 0.0, 0.0, 0.0, 0.0])
    rng = np.random.default_rng(0)
    first = pol.propose(STEP, DIRS, {}, [], rng)
    assert first is not None                      # never prunes everything
    assert pol.propose(STEP, DIRS, {}, [first], rng) is None
    assert pol.fallback(STEP, DIRS, {}, [first], rng) not in (None, first)


def test_bases_best_first_and_distinct(world):
    streams = PickStreams(world)
    pol = LearnedPolicy(world, streams, models=FakeModels([1, 1, 1, 1, 1]))
    orig = pol.score_bases

    def score(obj, grasp, seeds, place=None):
        pol.models._seeds = seeds
        return orig(obj, grasp, seeds, place)

    pol.score_bases = score
    g = streams.grasp("box0", DIRECTIONS[1])
    rng = np.random.default_rng(0)
    tried = []
    for _ in range(6):
        s = pol.propose(BSTEP, BASE, {"#g0": g}, tried, rng)
        assert s.shape == (3,) and np.all((s >= 0) & (s <= 1))
        assert all(np.max(np.abs(s - t)) > 0 for t in tried)
        tried.append(s)
    assert tried[0][0] < 0.05                     # the best of 128 candidates comes first
    assert tried[0][0] <= min(t[0] for t in tried[1:])


def test_straight_drive_check(world):
    """Robot at (-1.5, 0) facing +x, a 1.0 x 0.8 table at the origin: driving to the near side
    or round above it is straight, to the far side it is not; the check agrees with the
    base motion planner's own straight-line test."""
    from treetamp.world.motion import BASE_RES, base_diff
    from treetamp.world.motion import edge_free

    pol = LearnedPolicy(world, PickStreams(world), models=FakeModels([1, 1, 1, 1, 1]))
    poses = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 1.0], [-0.70, 0.0, 0.0], [-0.76, 0.0, 0.0]])
    got = pol.straight_free(poses)
    assert got.tolist() == [True, False, True, False, True]   # 7 mm from the table edge is free
    streams = PickStreams(world)
    free = lambda c: streams.cc.check(tuple(c), world.arm, self_check=False) is None  # noqa: E731
    start = np.array(world.base)
    assert [edge_free(start, q, free, base_diff, BASE_RES) for q in poses] == got.tolist()


def test_vectorised_seed_mapping_matches_the_stream(world):
    streams = PickStreams(world)
    pol = LearnedPolicy(world, streams, models=FakeModels([1, 1, 1, 1, 1]))
    rng = np.random.default_rng(1)
    for d in DIRECTIONS:
        g = streams.grasp("box0", d)
        seeds = rng.random((5, 3))
        poses = pol.base_seeds_to_poses("box0", g, seeds)
        for s, q in zip(seeds, poses):
            ref = streams.base_from_seed("box0", g, s)
            assert np.allclose(q, ref.as_tuple(), atol=2e-6)


def test_shipped_models_decide_fast(world):
    import time

    pol = LearnedPolicy(world, PickStreams(world))
    rng = np.random.default_rng(0)
    pol.propose(STEP, DIRS, {}, [], rng)           # renders the view and runs the CNN once
    t0 = time.perf_counter()
    for _ in range(100):
        pol.propose(STEP, DIRS, {}, [], rng)
    assert (time.perf_counter() - t0) / 100 < 0.002
    scores = pol.direction_scores("box0")
    assert set(scores) == {str(d) for d in DIRECTIONS} and all(0 <= v <= 1 for v in scores.values())
    pol.close()


def test_first_untried_walks_a_shared_ranking_like_a_fresh_scan():
    """Nodes sharing one ranking, each with a growing tried list (its own proposals, sometimes
    a foreign seed): the per-node cursor answers what a scan of the whole list answers."""
    from treetamp.heuristics.rankings import FRESH_FIRST, Rankings

    pol = Rankings()
    rng = np.random.default_rng(3)
    ranked = [rng.random(3) for _ in range(30)]
    nodes: list[list] = [[] for _ in range(4)]
    passed: set = set()
    for step in range(200):
        tried = nodes[int(rng.integers(len(nodes)))]
        seen = {np.asarray(t, dtype=float).tobytes() for t in tried}
        passed |= seen
        if tried:
            want = next((s for s in ranked if s.tobytes() not in seen), None)
        else:   # a new node: the best seed of the first few that no node has passed
            want = next((s for s in ranked[:FRESH_FIRST] if s.tobytes() not in passed), ranked[0])
        got = pol.first_untried("k", ranked, tried)
        assert (got is None and want is None) or np.array_equal(got, want), step
        if got is not None and rng.random() < 0.9:
            tried.append(got.copy())                  # the search keeps a copy as the child
        else:
            tried.append(rng.random(3))               # a seed from elsewhere


def test_a_new_node_starts_at_a_seed_no_node_has_passed():
    """A node that asks again passed its seeds; a new node of the same ranking begins at the
    best seed nobody passed, then walks the ranking in order."""
    from treetamp.heuristics.rankings import FRESH_FIRST, Rankings

    pol = Rankings()
    ranked = [np.full(3, i / 10.0) for i in range(10)]
    a: list = []
    for want in (0, 1, 2):
        got = pol.first_untried("k", ranked, a)
        assert np.array_equal(got, ranked[want])
        a.append(got.copy())
    b = [pol.first_untried("k", ranked, [])]       # s0, s1 passed by a; s2 only proposed so far
    assert np.array_equal(b[0], ranked[2])
    assert np.array_equal(pol.first_untried("k", ranked, b), ranked[0])   # then rank order
    assert np.array_equal(pol.first_untried("other", ranked, []), ranked[0])  # per ranking
    c: list = []
    for i in range(FRESH_FIRST):                   # every one of the first few passed
        c.append(ranked[i].copy())
        pol.first_untried("k", ranked, c)
    assert np.array_equal(pol.first_untried("k", ranked, []), ranked[0])
