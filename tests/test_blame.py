"""Blame without culprits, blame that is right, removable actions (issue 20, items 1 and 2).

A kitchen on a line, in the shape of PDDLStream's continuous_tamp `cook` and `dual`: the
streams return True/False and poses, they never name what is in the way.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from treetamp.engine import Generator, make_problem, solve
from treetamp.lang.ast import Atom
from treetamp.lang.pddl import parse_domain, parse_problem
from treetamp.search.blame import CONFIRM_MIN, FORGET_AFTER, BlameBook
from treetamp.search.interfaces import Decision, Failure
from treetamp.search.nodes import Branch, Node, segment_operators
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

WIDTH = 2.0

DOMAIN = """
(define (domain line-kitchen)
  (:requirements :strips :equality :derived-predicates :negative-preconditions
                 :universal-preconditions :action-costs)
  (:predicates (Block ?b) (Region ?r) (Stove ?r) (Placeable ?b ?r) (Pose ?b ?p)
               (Contain ?b ?p ?r) (CFree ?b ?p ?b2 ?p2)
               (AtPose ?b ?p) (Holding ?b) (HandEmpty) (Cooked ?b) (In ?b ?r))
  (:action pick :parameters (?b ?p)
    :precondition (and (AtPose ?b ?p) (HandEmpty))
    :effect (and (Holding ?b) (not (AtPose ?b ?p)) (not (HandEmpty)) (increase (total-cost) 1)))
  (:action place :parameters (?b ?p)
    :precondition (and (Holding ?b) (Pose ?b ?p)
                       (forall (?b2 ?p2) (imply (and (Pose ?b2 ?p2) (AtPose ?b2 ?p2))
                                                (CFree ?b ?p ?b2 ?p2))))
    :effect (and (AtPose ?b ?p) (HandEmpty) (not (Holding ?b)) (increase (total-cost) 1)))
  (:action cook :parameters (?b ?r)
    :precondition (and (Stove ?r) (In ?b ?r))
    :effect (and (Cooked ?b) (increase (total-cost) 1)))
  (:derived (In ?b ?r) (exists (?p) (and (Contain ?b ?p ?r) (AtPose ?b ?p)))))
"""

STREAMS = """
(define (stream line-kitchen)
  (:stream s-region :inputs (?b ?r) :domain (Placeable ?b ?r) :outputs (?p)
    :certified (and (Pose ?b ?p) (Contain ?b ?p ?r)))
  (:stream t-region :inputs (?b ?p ?r) :domain (and (Pose ?b ?p) (Placeable ?b ?r))
    :certified (Contain ?b ?p ?r))
  (:stream t-cfree :inputs (?b ?p ?b2 ?p2) :domain (and (Pose ?b ?p) (Pose ?b2 ?p2))
    :certified (CFree ?b ?p ?b2 ?p2)))
"""


def _kitchen(regions: dict, blocks: dict, placeable: dict, goal, stoves=(), seed: int = 0):
    rng = np.random.default_rng(seed)

    def gen(b, r):
        lo, hi = regions[r][0] + WIDTH / 2, regions[r][1] - WIDTH / 2
        while hi >= lo:
            yield (np.array([rng.uniform(lo, hi)]),)

    def inside(b, p, r):
        return regions[r][0] <= p[0] - WIDTH / 2 and p[0] + WIDTH / 2 <= regions[r][1]

    def cfree(b, p, b2, p2):
        return b == b2 or abs(float(p[0]) - float(p2[0])) > WIDTH

    init = [("HandEmpty",)] + [("Region", r) for r in regions] + [("Stove", s) for s in stoves]
    for b, x in blocks.items():
        p = np.array([x])
        init += [("Block", b), ("Pose", b, p), ("AtPose", b, p)]
        init += [("Placeable", b, r) for r in placeable[b]]
    return make_problem(DOMAIN, STREAMS, init, goal,
                        {"s-region": Generator(gen), "t-region": inside, "t-cfree": cfree})


def cook_problem(seed: int = 0):
    """a must be cooked on the stove and end on the table, where b stands: b must leave
    first, to the shelf, which a leaves when it goes to the stove."""
    regions = {"shelf": (-10.0, -5.0), "table": (-2.0, 2.0), "stove": (5.0, 10.0)}
    return _kitchen(regions, {"a": -7.35, "b": 0.43},
                    {"a": ("shelf", "table", "stove"), "b": ("shelf", "table")},
                    ("and", ("Cooked", "a"), ("In", "a", "table")), stoves=("stove",), seed=seed)


def _replay_cook(plan) -> bool:
    at = {"a": -7.35, "b": 0.43}
    cooked = False
    for name, args in plan:
        if name == "pick":
            at.pop(args[0])
        elif name == "place":
            x = float(args[1][0])
            if any(abs(x - y) <= WIDTH for y in at.values()):
                return False
            at[args[0]] = x
        elif name == "cook":
            cooked = 5 + 1 <= at.get("a", -99) <= 10 - 1
    return cooked and -1 <= at.get("a", -99) <= 1


# ---------------------------------------------------------------- item 1: blame without culprits
def test_the_block_in_the_way_is_found_without_culprits_and_moved_in_time():
    """Before: every skeleton that fails on b also picks b up (after placing a), so b was
    never blamed, and the optimistic region tests hid the three placements a needs; no plan
    in 30 s. Now the failed CFree test names b's pose, its question asks for b away *before*
    a's table placement, and region tests that fail on every pose of a region are refuted."""
    sol = solve(cook_problem(0), seed=0, time_limit=20)
    assert sol.solved and _replay_cook(sol.plan)
    assert sol.stats["time_s"] < 10
    assert any(o.fact[:2] == ("atpose", "b") and o.before[0] == "place"
               for o in sol.result.blame.obstructions)
    names = [a.name for a in sol.plan]
    assert names.count("place") == 3 and sol.stats["removable"] == 0


def test_a_region_that_holds_no_block_is_refuted_not_tried_forever():
    """PDDLStream's `dual`: the goal says red or green for each block, red is narrower than a
    block. Before: the goal's support picked red for poses drawn in green (its test is
    optimistically true), and every skeleton failed there. Now the test is refuted on the
    poses of each generator, and the generator of red, which gives nothing, closes its
    branches."""
    regions = {"floor": (-10.0, 10.0), "red": (-10.0, -8.5), "green": (5.0, 10.0)}
    goal = ("and", ("or", ("In", "a", "red"), ("In", "a", "green")),
            ("or", ("In", "b", "red"), ("In", "b", "green")))
    prob = _kitchen(regions, {"a": 0.0, "b": -3.0}, {"a": tuple(regions), "b": tuple(regions)}, goal)
    sol = solve(prob, seed=0, time_limit=20)
    assert sol.solved and sol.stats["time_s"] < 10
    refuted = sol.result.blame.refuted
    assert any(r.stream == "s-region" and r.inputs[1] == "red" and r.certain for r in refuted) or \
        any(r.stream == "t-region" and r.inputs[2] == "red" for r in refuted)
    xs = [float(a.args[1][0]) for a in sol.plan if a.name == "place"]
    assert len(xs) == 2 and all(6 <= x <= 9 for x in xs) and abs(xs[0] - xs[1]) > WIDTH


# ---------------------------------------------------------------- item 2: blame that is right
def _tree(n_samples: int):
    """A branch: a generator of b's pose, then a test of it against c where c stands."""
    gen = StreamStep("s-region", ("b", "floor"), ("#p0",), (("pose", "b", "#p0"),))
    test = StreamStep("t-cfree", ("b", "#p0", "c", "pc"), (), (("cfree", "b", "#p0", "c", "pc"),))
    place = ActionStep("place", ("b", "#p0"))
    sk = Skeleton((ActionStep("pick", ("b", "pb")), place),
                  (ActionStep("pick", ("b", "pb")), gen, test, place))
    kinds = {"s-region": Decision("continuous", dim=0)}
    br = Branch(sk, segment_operators(sk.operators, lambda s: kinds.get(s.name)), 0)
    root = Node(0, "skeleton", branch=br)
    dec = Node(1, "decision", parent=root, branch=br, level=1)
    root.children.append(dec)
    kids = []
    for i in range(n_samples):
        t = Node(10 + i, "transition", parent=dec, branch=br, level=2)
        dec.children.append(t)
        kids.append(t)
    return test, kids


def _fail(book: BlameBook, test, node, i: int) -> None:
    term = Node(100 + i, "terminal", parent=node, branch=node.branch, level=node.level)
    node.children.append(term)
    book.failed(test, node, term, Failure("t-cfree", "false"),
                frozenset({("atpose", "c", "pc")}), None, pure=False)


def test_a_bystander_that_one_sample_in_ten_hits_is_not_blamed():
    book = BlameBook()
    test, kids = _tree(10)
    _fail(book, test, kids[0], 0)
    _fail(book, test, kids[1], 1)
    assert not book.blame.obstructions                 # two of ten draws: bad luck
    for i in range(2, 6):
        _fail(book, test, kids[i], i)
    ob = next(iter(book.blame.obstructions))            # six of ten: c is in the way
    assert ob.fact == ("atpose", "c", "pc") and ob.before[0] == "place" and book.blame["c"] > 0


def test_an_obstruction_whose_undoing_does_not_help_is_forgotten():
    book = BlameBook()
    test, kids = _tree(CONFIRM_MIN)
    for i, k in enumerate(kids):
        _fail(book, test, k, i)
    ob = next(iter(book.blame.obstructions))
    moved = StreamStep("t-cfree", ("b", "#p3", "c", "#p9"), ())
    for _ in range(FORGET_AFTER - 1):
        book.ran(moved, False, lambda: frozenset())      # c moved away, still failing
    assert ob in book.blame.obstructions
    book.ran(moved, False, lambda: frozenset())
    assert ob not in book.blame.obstructions and ob in book.forgotten and "c" not in book.blame


def test_an_obstruction_that_helps_once_is_kept():
    book = BlameBook()
    test, kids = _tree(CONFIRM_MIN)
    for i, k in enumerate(kids):
        _fail(book, test, k, i)
    moved = StreamStep("t-cfree", ("b", "#p3", "c", "#p9"), ())
    book.ran(moved, True, lambda: frozenset())
    for _ in range(3 * FORGET_AFTER):
        book.ran(moved, False, lambda: frozenset())
    assert book.blame.obstructions


def _probe_tree():
    """A branch: a discrete choice of side, then a probe of that side of box0."""
    side = StreamStep("side", ("box0",), ("#d0",), (("side", "box0", "#d0"),))
    probe = StreamStep("probe", ("box0", "#d0"), ("#g0",), (("grasp", "box0", "#d0", "#g0"),))
    pick = ActionStep("pick", ("box0", "p-box0", "#g0"))
    sk = Skeleton((pick,), (side, probe, pick))
    kinds = {"side": Decision("discrete", choices=("front", "top"))}
    br = Branch(sk, segment_operators(sk.operators, lambda s: kinds.get(s.name)), 0)
    root = Node(0, "skeleton", branch=br)
    dec = Node(1, "decision", parent=root, branch=br, level=0)
    root.children.append(dec)
    return probe, dec


def _side(book: BlameBook, probe, dec, i: int, named: tuple, passed: bool = False) -> None:
    t = Node(10 + i, "transition", parent=dec, branch=dec.branch, level=1, decision=i)
    dec.children.append(t)
    if passed:
        t.children.append(Node(50 + i, "transition", parent=t, branch=dec.branch, level=2))
        return
    term = Node(100 + i, "terminal", parent=t, branch=dec.branch, level=1)
    t.children.append(term)
    book.failed(probe, t, term, Failure("probe", "grasp-infeasible", culprits=named),
                frozenset({("atpose", "box1", "p-box1")}), None)


@pytest.mark.parametrize("other_side", ["wall", "free"])
def test_a_box_closing_one_side_is_blamed_only_when_no_side_is_free(other_side):
    """The hand probe hits box1 at the front of box0. In a pocket (the top closed by a shelf)
    moving box1 is the way out; beside a free side (packing's boxes stand close) it is not,
    and before, it was blamed at once and opened futile "move box1 first" skeletons."""
    book = BlameBook()
    probe, dec = _probe_tree()
    _side(book, probe, dec, 0, ("box1", "p-box1"))
    assert not book.blame.obstructions              # one side of two tried
    # the last side: a wall (its failure names nothing itself), or free
    _side(book, probe, dec, 1, (), passed=other_side == "free")
    assert bool(book.blame.obstructions) == (other_side == "wall")


# ---------------------------------------------------------------- the targeted question
BLOCKS = """
(define (domain stack)
  (:requirements :strips :negative-preconditions)
  (:predicates (On ?x ?y) (OnTable ?x) (Clear ?x) (HandEmpty) (Holding ?x) (Clean ?x))
  (:action unstack :parameters (?x ?y)
    :precondition (and (On ?x ?y) (Clear ?x) (HandEmpty))
    :effect (and (Holding ?x) (Clear ?y) (not (On ?x ?y)) (not (Clear ?x)) (not (HandEmpty))))
  (:action stack :parameters (?x ?y)
    :precondition (and (Holding ?x) (Clear ?y))
    :effect (and (On ?x ?y) (Clear ?x) (HandEmpty) (not (Holding ?x)) (not (Clear ?y))))
  (:action putdown :parameters (?x)
    :precondition (Holding ?x)
    :effect (and (OnTable ?x) (Clear ?x) (HandEmpty) (not (Holding ?x))))
  (:action pickup :parameters (?x)
    :precondition (and (OnTable ?x) (Clear ?x) (HandEmpty))
    :effect (and (Holding ?x) (not (OnTable ?x)) (not (Clear ?x)) (not (HandEmpty))))
  (:action wipe :parameters (?x)
    :precondition (and (HandEmpty) (OnTable ?x))
    :effect (Clean ?x)))
"""


def test_a_goal_that_puts_the_blocker_back_is_no_contradiction():
    """b stands on a; a must be wiped with b back on it. `GOAL and (not (On b a))` asked for
    the impossible; the question now wants b off a *when a is wiped*."""
    from treetamp.engine.targeted import question, rename
    from treetamp.lang.ast import StreamFile
    from treetamp.search.blame import Obstruction
    from treetamp.skeleton.generate import generate_skeletons

    dom = parse_domain(BLOCKS)
    prob = parse_problem("(define (problem p) (:domain stack) (:objects a b) "
                         "(:init (OnTable a) (On b a) (Clear b) (HandEmpty)) "
                         "(:goal (and (Clean a) (On b a))))", dom)
    # wipe needs a on the table only, so K* alone wipes with b on a: the obstruction says no.
    ob = Obstruction(("on", "b", "a"), ("wipe", ((0, "a"),), ()), "t", ())
    q = question(dom, StreamFile("none", ()), prob, [ob])
    assert not any(getattr(p, "arg", None) == Atom("on", ("b", "a")) for p in q.problem.goal.parts)
    rep = generate_skeletons(q.domain, StreamFile("none", ()), q.problem, k=1)
    acts = [a.action for a in rename(rep.skeletons[0], q.renames).actions]
    assert acts == ["unstack", "putdown", "wipe", "pickup", "stack"]


# ---------------------------------------------------------------- removable actions
def _detour(extra: bool) -> tuple:
    """blocks2d's domain: a into the goal region, and (extra) block c picked up at the end."""
    from pathlib import Path

    from treetamp.lang.streams import parse_streams

    here = Path(__file__).parent.parent / "examples"
    dom = parse_domain((here / "blocks2d_domain.pddl").read_text())
    streams = parse_streams((here / "blocks2d_stream.pddl").read_text(), "<s>", dom)
    prob = parse_problem("(define (problem p) (:domain blocks2d) (:objects a c pa pc home goal) "
                         "(:init (HandEmpty) (CanMove) (Conf home) (AtConf home) (Region goal) "
                         "(Block a) (Block c) (Pose a pa) (Pose c pc) (AtPose a pa) (AtPose c pc)) "
                         "(:goal (and (In a goal) (AtConf home))))", dom, "<p>", streams)

    def cert(*facts):
        return StreamStep("s", (), (), tuple(facts))
    acts = [ActionStep("move", ("home", "#t0", "#q0")), ActionStep("pick", ("a", "pa", "#q0")),
            ActionStep("move", ("#q0", "#t1", "#q1")), ActionStep("place", ("a", "#p1", "#q1"))]
    ops = [cert(("motion", "home", "#t0", "#q0"), ("kin", "a", "pa", "#q0")), acts[0], acts[1],
           cert(("motion", "#q0", "#t1", "#q1"), ("kin", "a", "#p1", "#q1"), ("pose", "a", "#p1"),
                ("contained", "a", "#p1", "goal"), ("cfree", "a", "#p1", "c", "pc")), acts[2], acts[3]]
    if extra:
        more = [ActionStep("move", ("#q1", "#t2", "#q2")), ActionStep("pick", ("c", "pc", "#q2")),
                ActionStep("move", ("#q2", "#t3", "home"))]
        ops += [cert(("motion", "#q1", "#t2", "#q2"), ("kin", "c", "pc", "#q2"),
                     ("motion", "#q2", "#t3", "home"))] + more
    else:
        more = [ActionStep("move", ("#q1", "#t2", "home"))]
        ops += [cert(("motion", "#q1", "#t2", "home"))] + more
    return dom, streams, prob, Skeleton(tuple(acts + more), tuple(ops))


@pytest.mark.parametrize("extra", [True, False])
def test_picking_up_a_block_no_goal_names_is_removable(extra):
    from treetamp.skeleton.removable import count_removable, reduce, removable

    dom, streams, prob, sk = _detour(extra)
    sets = removable(dom, streams, prob, sk)
    if extra:
        # the pick of c goes; the moves to c and home join into one move home
        assert sets == [(5,)] and count_removable(sets, sk, dom) == 1
        assert reduce(dom, streams, prob, sk) == (tuple(range(7)), 1, 1)   # a join: kept, counted
    else:
        assert sets == [] and reduce(dom, streams, prob, sk)[1:] == (0, 0)


def test_an_action_that_goes_without_re_planning_a_motion_is_left_out():
    """PDDLStream's `temporal` once had a fourth start-cooking that nothing needed: a pure drop.
    Here block c is picked up at home, after the goal holds."""
    from treetamp.skeleton.removable import reduce

    dom, streams, prob, sk = _detour(False)
    pick = ActionStep("pick", ("c", "pc", "home"))
    sk = Skeleton(sk.actions + (pick,),
                  sk.operators + (StreamStep("s", (), (), (("kin", "c", "pc", "home"),)), pick))
    assert reduce(dom, streams, prob, sk) == (tuple(range(5)), 1, 0)
    sol = solve(cook_problem(0), seed=0, time_limit=20)
    assert sol.stats["removable"] == 0 and "removable_dropped" in sol.stats


# ---------------------------------------------------------------- the occupied family
def test_occupied_scenes_hold_a_box_in_the_goal_region_that_must_move_first():
    from treetamp.streams.place import PlaceStreams
    from treetamp.world.generate import generate_scenes
    from treetamp.world.sim import World
    from treetamp.world.types import Placement

    specs = generate_scenes("occupied", 2, 0)
    assert [s.goal for s in specs] == ["(On box0 tray1)"] * 2
    spec = specs[0]
    tray = spec.regions[0]
    pot = spec.box("box1")
    assert math.hypot(pot.pose[0] - tray.center[0], pot.pose[1] - tray.center[1]) < 1e-9
    world = World(spec)
    try:
        s = PlaceStreams(world)
        got = [s.placement("box0", "tray1", seed) for seed in np.random.default_rng(0).random((80, 3))]
        assert not any(isinstance(g, Placement) for g in got)
        named = [g.culprits for g in got if g.reason == "occupied"]
        assert named and all(c == ("box1", "p-box1") for c in named)
        world.box_poses["box1"] = (tray.center[0] + 0.3, tray.center[1], world.box_poses["box1"][2], 0.0)
        world.sync()
        assert any(isinstance(s.placement("box0", "tray1", sd), Placement)
                   for sd in np.random.default_rng(1).random((40, 3)))
    finally:
        world.close()
