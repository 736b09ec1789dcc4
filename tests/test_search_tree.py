"""EXPAND-TEST, CHILD-SELECT, the max backup and dead-node pruning, by hand and in a search."""
from __future__ import annotations

import numpy as np
import pytest

from treetamp.search import Decision, RandomPolicy, SearchConfig, search
from treetamp.search.nodes import Branch, Node, Segment, segment_operators
from treetamp.search.tree import backup, child_select, expand_test, widening_allows
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

from .test_search_support import TableRunner, chain_skeleton, fail, pick_runner, pick_skeleton

CONT = Decision("continuous", dim=2)
DISC = Decision("discrete", ("a", "b", "c"))


def lone_node(kind: str, decision: Decision | None = None) -> Node:
    step = StreamStep("s", (), ("#x",))
    seg = Segment(kind, (step,), decision)  # type: ignore[arg-type]
    branch = Branch(Skeleton(actions=(), operators=(step,)), (seg,), 0)
    return Node(id=0, kind=kind, branch=branch)  # type: ignore[arg-type]


def add_child(parent: Node, value: float, alive: bool, visits: int = 1) -> Node:
    child = Node(id=len(parent.children) + 1, kind="terminal", parent=parent,
                 reward=value, value=value, alive=alive, visits=visits)
    parent.children.append(child)
    return child


# --- segmentation ---------------------------------------------------------------------------

def test_depths_follow_the_operator_plan():
    runner = pick_runner()
    segs = segment_operators(pick_skeleton().operators, runner.decision)
    assert [s.kind for s in segs] == ["decision", "transition", "decision", "transition"]
    assert [len(s.steps) for s in segs] == [1, 1, 1, 5]
    # leading steps without a decision form one transition depth too
    lead = segment_operators(chain_skeleton(("t1", "t2", "d")).operators,
                             TableRunner({"d": CONT}).decision)
    assert [(s.kind, len(s.steps)) for s in lead] == [("transition", 2), ("decision", 1),
                                                      ("transition", 1)]


# --- EXPAND-TEST ------------------------------------------------------------------------------

def test_widening_threshold_by_hand():
    # children < sqrt(visits / 13.5): a 2nd child at visit 14, a 3rd at 55, a 4th at 122
    allowed = [v for v in range(1, 130) if widening_allows(1, v, 13.5)]
    assert allowed[0] == 14
    assert [v for v in range(1, 130) if widening_allows(2, v, 13.5)][0] == 55
    assert [v for v in range(1, 130) if widening_allows(3, v, 13.5)][0] == 122


def test_continuous_node_expands_by_widening_or_when_no_child_is_alive():
    cfg = SearchConfig()
    node = lone_node("decision", CONT)
    node.visits = 1
    assert expand_test(node, cfg)
    add_child(node, 0.1, alive=True)
    node.visits = 13
    assert not expand_test(node, cfg)
    node.visits = 14
    assert expand_test(node, cfg)
    node.visits = 13
    node.children[0].alive = False
    assert expand_test(node, cfg)          # nothing alive: expand despite the widening law


def test_continuous_cap_makes_the_node_closable():
    cfg = SearchConfig(max_continuous_children=2)
    node = lone_node("decision", CONT)
    add_child(node, 0.1, alive=False)
    add_child(node, 0.1, alive=False)
    node.visits = 1000
    assert not expand_test(node, cfg)
    backup([node], cfg)
    assert not node.alive


def test_transition_retries_only_when_no_child_is_alive_and_is_capped():
    cfg = SearchConfig(max_transition_tries=2)
    node = lone_node("transition")
    assert expand_test(node, cfg)
    add_child(node, 0.1, alive=True)
    assert not expand_test(node, cfg)
    node.children[0].alive = False
    assert expand_test(node, cfg)
    add_child(node, 0.1, alive=False)
    assert not expand_test(node, cfg)
    backup([node], cfg)
    assert not node.alive


def test_discrete_node_expands_until_every_choice_is_tried():
    cfg = SearchConfig()
    node = lone_node("decision", DISC)
    for _ in DISC.choices:
        assert expand_test(node, cfg)
        add_child(node, 0.1, alive=True)
    assert not expand_test(node, cfg)


def test_discrete_decision_stops_expanding_in_a_search():
    # d (discrete, 3 choices) -> c (continuous, always fails, never closes): d keeps 3 children.
    runner = TableRunner({"d": DISC, "c": CONT}, {"c": lambda *a: fail("nope")})
    cfg = SearchConfig(max_continuous_children=None, max_iterations=60)
    res = search([chain_skeleton(("d", "c"))], runner, RandomPolicy(), np.random.default_rng(0), cfg)
    d_node = res.root.children[0].children[0]
    assert d_node.kind == "decision" and d_node.visits == 60
    assert sorted(c.decision for c in d_node.children) == ["a", "b", "c"]
    assert sum(1 for name, _, _ in runner.calls if name == "d") == 3
    assert d_node.alive


def test_horizon_is_the_next_decision_of_the_same_stream():
    runner = TableRunner({"d": DISC, "c": CONT, "x": CONT})
    segs = segment_operators(chain_skeleton(("d", "c", "d", "x")).operators, runner.decision)
    branch = Branch(chain_skeleton(("d", "c", "d", "x")), segs, 0)
    # depths: 0 d, 1 c, 2 d, 3 x, 4 the finishing action; none later -> depth_total + 1 = 6
    assert branch.horizons == (2, 6, 6, 6, 6)


def test_discrete_node_tries_another_choice_only_for_a_failure_before_its_horizon():
    cfg = SearchConfig()
    runner = TableRunner({"d": DISC, "c": CONT, "x": CONT})
    skel = chain_skeleton(("d", "c", "d", "x"))
    branch = Branch(skel, segment_operators(skel.operators, runner.decision), 0)
    node = Node(id=0, kind="decision", branch=branch, level=0)
    assert expand_test(node, cfg)                  # no child yet
    add_child(node, 0.1, alive=True)
    node.last_end = 3                              # the last descent failed at depth 3 >= 2
    assert not expand_test(node, cfg)
    node.last_end = 1                              # ... at depth 1, before the next "d"
    assert expand_test(node, cfg)
    node.last_end = None                           # a descent that got stuck: expand
    assert expand_test(node, cfg)
    node.last_end = 3
    node.children[0].alive = False                 # nothing alive: expand whatever the depth
    assert expand_test(node, cfg)


@pytest.mark.parametrize("failing,first_children", [("x", 1), ("c", 3)])
def test_a_deep_failure_leaves_the_earlier_discrete_choice_alone(failing, first_children):
    # d -> c -> d -> x: a failure of x (depth 3) is past the first d's horizon (the second d,
    # depth 2), so only the second d tries its other choices; a failure of c (depth 1) is the
    # first d's, which tries all three.
    runner = TableRunner({"d": DISC, "c": CONT, "x": CONT}, {failing: lambda *a: fail("nope")})
    cfg = SearchConfig(max_continuous_children=None, max_iterations=12)
    res = search([chain_skeleton(("d", "c", "d", "x"))], runner, RandomPolicy(),
                 np.random.default_rng(0), cfg)
    first = res.root.children[0].children[0]
    assert first.level == 0 and len(first.children) == first_children
    if failing == "x":
        second = first.children[0].children[0]
        assert second.level == 2 and len(second.children) == 3


@pytest.mark.parametrize("iterations,children", [(1, 1), (13, 1), (14, 2), (54, 2), (55, 3),
                                                 (121, 3), (122, 4)])
def test_widening_adds_children_at_the_right_visit_counts(iterations, children):
    # c1 (continuous) -> c2 (continuous, always fails, never closes): c1's children stay alive,
    # so only the widening law adds them.
    runner = TableRunner({"c1": CONT, "c2": CONT}, {"c2": lambda *a: fail("nope")})
    cfg = SearchConfig(max_continuous_children=None, max_iterations=iterations)
    res = search([chain_skeleton(("c1", "c2"))], runner, RandomPolicy(),
                 np.random.default_rng(1), cfg)
    c1 = res.root.children[0].children[0]
    assert c1.visits == iterations
    assert len(c1.children) == children


# --- CHILD-SELECT and dead nodes -------------------------------------------------------------

def test_child_select_never_picks_a_dead_child():
    cfg = SearchConfig()
    node = lone_node("decision", DISC)
    node.visits = 50
    add_child(node, 5.0, alive=False, visits=1)   # best value, least visited, but dead
    live = add_child(node, 0.01, alive=True, visits=40)
    assert child_select(node, cfg) is live
    trans = lone_node("transition")
    add_child(trans, 0.0, alive=False, visits=0)
    live_t = add_child(trans, 0.0, alive=True, visits=9)
    assert child_select(trans, cfg) is live_t
    live_t.alive = False
    assert child_select(trans, cfg) is None


def test_a_dead_subtree_is_never_selected_in_a_search():
    # Unsolvable pick: only +X has a grasp, and no base position works. Same seed, two
    # lengths: the longer run replays the shorter, so a node dead in the short run must
    # not gain a single visit in the long one.
    def run(n: int):
        runner = pick_runner(base_ok=False)
        cfg = SearchConfig(max_iterations=n)
        return runner, search([pick_skeleton()], runner, RandomPolicy(),
                              np.random.default_rng(3), cfg)

    _, short = run(15)
    runner, long = run(200)
    dead_short = {n.id: n.visits for n in short.root.walk() if not n.alive}
    long_nodes = {n.id: n for n in long.root.walk()}
    assert len(dead_short) > 10
    for node_id, visits in dead_short.items():
        assert long_nodes[node_id].visits == visits
    # and a blocked direction's grasp is sampled exactly max_transition_tries times
    for d in ("+Z", "-X", "+Y", "-Y"):
        assert sum(1 for name, b, _ in runner.calls
                   if name == "sample-grasp" and b["#d0"] == d) == 3


# --- backup ----------------------------------------------------------------------------------

def test_backup_is_a_max_not_a_mean():
    cfg = SearchConfig()
    top = lone_node("transition")
    mid = Node(id=9, kind="decision", parent=top, branch=lone_node("decision", DISC).branch)
    top.children.append(mid)
    for v in (0.05, 0.7, 0.3):
        add_child(mid, v, alive=False)
    leaf = mid.children[1]
    backup([top, mid, leaf], cfg)
    assert mid.value == pytest.approx(0.7)
    assert top.value == pytest.approx(0.7)
    assert leaf.value == pytest.approx(0.7)        # a terminal's value is its reward
    # a later, worse reward does not pull the max down
    add_child(mid, 0.01, alive=False)
    backup([top, mid, mid.children[-1]], cfg)
    assert mid.value == pytest.approx(0.7) and top.value == pytest.approx(0.7)


def test_dead_propagates_up_when_nothing_can_expand():
    cfg = SearchConfig()
    top = lone_node("transition")
    mid = Node(id=9, kind="decision", parent=top, branch=lone_node("decision", DISC).branch)
    top.children.append(mid)
    for _ in DISC.choices:                          # every choice tried, all dead
        add_child(mid, 0.1, alive=False)
    backup([top, mid, mid.children[-1]], cfg)
    assert not mid.alive
    assert top.alive                                # the transition may still retry
    top.children.extend([Node(id=20, kind="terminal", alive=False, reward=0.0),
                         Node(id=21, kind="terminal", alive=False, reward=0.0)])
    backup([top], cfg)
    assert not top.alive                            # three tries, all dead


def test_action_steps_are_transition_steps():
    runner = pick_runner()
    assert runner.decision(ActionStep("pick", ("box1",))) is None


def test_a_failure_naming_a_box_set_down_earlier_presses_that_placement():
    """The pick of box1 fails on box15, set down two depths up: the placement of box15 (a
    sample on real inputs, box15 first) gets the pressure, not the base sample between; a
    box the branch never set down presses nothing."""
    from treetamp.search.expand import Expander
    from treetamp.search.interfaces import Failure
    from treetamp.search.tree import PRESSURE

    runner = TableRunner({"sample-place-pose": CONT, "sample-base-position": CONT})
    ops = (StreamStep("sample-place-pose", ("box15", "blue"), ("#p0",)),
           StreamStep("sample-base-position", ("box15", "#p0"), ("#q0",)),
           StreamStep("inverse-kinematics", ("box1", "p-box1", "#q0"), ("#a0",)))
    skel = Skeleton(actions=(), operators=ops)
    branch = Branch(skel, segment_operators(ops, runner.decision), 0)
    place = Node(id=0, kind="decision", branch=branch, level=0, visits=10)
    base = Node(id=1, kind="decision", branch=branch, level=1, parent=place)
    ik = Node(id=2, kind="transition", branch=branch, level=2, parent=base)
    place.children.append(base)
    cfg = SearchConfig()
    assert not expand_test(place, cfg)                # 10 visits: no second child yet
    Expander._press(ik, Failure("inverse-kinematics", "collision", culprits=("box7", "p-box7")))
    assert place.pressure == 0 and base.pressure == 0
    Expander._press(ik, Failure("inverse-kinematics", "collision", culprits=("box15", "p-box15")))
    assert place.pressure == 1 and base.pressure == 0
    assert widening_allows(1, place.visits + PRESSURE, cfg.widening_k) and expand_test(place, cfg)


def test_a_sample_that_fails_on_its_own_presses_nothing_above():
    """box1's own placement sample lands too near box15 (set down above): that sample's own
    widening answers it, box15's placement is not pressed. The same name from a later step
    (box1's IK) still presses it."""
    from treetamp.search.expand import Expander
    from treetamp.search.interfaces import Failure

    runner = TableRunner({"sample-place-pose": CONT})
    ops = (StreamStep("sample-place-pose", ("box15", "sink"), ("#p0",)),
           StreamStep("sample-place-pose", ("box1", "sink"), ("#p1",)),
           StreamStep("inverse-kinematics", ("box1", "#p1"), ("#a0",)))
    skel = Skeleton(actions=(), operators=ops)
    branch = Branch(skel, segment_operators(ops, runner.decision), 0)
    place15 = Node(id=0, kind="decision", branch=branch, level=0, visits=3)
    place1 = Node(id=1, kind="decision", branch=branch, level=1, parent=place15)
    place15.children.append(place1)
    occupied = Failure("sample-place-pose", "occupied", culprits=("box15", "p-box15"))
    Expander._press(place1, occupied, own_sample=True)
    assert place15.pressure == 0
    Expander._press(place1, occupied)
    assert place15.pressure == 1
