"""Skeleton generation on hand-made domains with known answers, and on the shipped pick domain
with the real K* binary (no mock)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from treetamp.lang.pddl import load_domain, load_problem
from treetamp.lang.streams import load_streams
from treetamp.skeleton.generate import generate_skeletons
from treetamp.skeleton.instantiate import instantiate
from treetamp.skeleton.plans import Rejected, SkeletonBuilder, canonical
from treetamp.skeleton.types import ActionStep, Skeleton, StreamStep

DATA = Path(__file__).parent / "data"
PKG = Path(__file__).parents[1] / "src" / "treetamp" / "data"


def task(prefix: str, folder: Path = DATA):
    d = load_domain(folder / f"{prefix}_domain.pddl")
    s = load_streams(folder / f"{prefix}_stream.pddl", d)
    return d, s, load_problem(folder / f"{prefix}_problem.pddl", d, s)


def test_instantiation_is_layered_and_one_placeholder_per_instance():
    d, s, p = task("route")
    opt = instantiate(d, s, p)
    # find-route on every ordered pair of the three places (including a->a): 9 instances, 1 layer.
    assert len(opt.instances) == 9 and opt.levels == 1
    assert sorted(ph.name for ph in opt.placeholders) == [f"#r{i}" for i in range(9)]
    assert {ph.type for ph in opt.placeholders} == {"route"}   # typed from Route's declaration


def test_route_domain_has_exactly_two_loopless_skeletons():
    d, s, p = task("route")
    report = generate_skeletons(d, s, p, k=5)
    assert [str(a) for sk in report.skeletons for a in sk.actions] == [
        "(go a #r0 c)", "(go a #r0 b)", "(go b #r1 c)"]
    assert report.exhausted and report.rejected["loop"] > 0
    assert [str(o) for o in report.skeletons[1].operators] == [
        "find-route(a b) -> (#r0)", "(go a #r0 b)", "find-route(b c) -> (#r1)", "(go b #r1 c)"]


def builder(prefix="route"):
    d, s, p = task(prefix)
    return SkeletonBuilder(d, s, p, instantiate(d, s, p))


def route_ph(b: SkeletonBuilder, src: str, dst: str) -> str:
    return next(i.outputs[0] for i in b.opt.instances if i.inputs == (src, dst))


def test_loops_early_goals_and_duplicates_are_rejected():
    b = builder()
    ab, ba, ac, bc = (route_ph(b, *x) for x in ("ab", "ba", "ac", "bc"))
    first = b.build([("go", "a", ab, "b"), ("go", "b", bc, "c")], 2, 0)
    assert isinstance(first, Skeleton)
    assert [str(o) for o in first.operators] == [
        "find-route(a b) -> (#r0)", "(go a #r0 b)", "find-route(b c) -> (#r1)", "(go b #r1 c)"]
    loop = b.build([("go", "a", ab, "b"), ("go", "b", ba, "a"), ("go", "a", ac, "c")], 3, 1)
    assert loop == Rejected("loop")
    early = b.build([("go", "a", ac, "c"), ("go", "c", route_ph(b, "c", "b"), "b"),
                     ("go", "b", bc, "c")], 3, 2)
    assert early == Rejected("early-goal")
    assert b.build([("go", "a", ab, "b"), ("go", "b", bc, "c")], 2, 3) == Rejected("duplicate")
    assert b.build([("go", "a", bc, "c")], 1, 4) == Rejected("inapplicable")


def test_canonical_names_follow_first_appearance():
    ops = [StreamStep("find-route", ("a", "b"), ("#r7",)), ActionStep("go", ("a", "#r7", "b")),
           StreamStep("find-route", ("b", "c"), ("#r2",)), ActionStep("go", ("b", "#r2", "c"))]
    renamed = [StreamStep("find-route", ("a", "b"), ("#r3",)), ActionStep("go", ("a", "#r3", "b")),
               StreamStep("find-route", ("b", "c"), ("#r0",)), ActionStep("go", ("b", "#r0", "c"))]
    one = canonical([o for o in ops if isinstance(o, ActionStep)], ops, 2, 0)
    two = canonical([o for o in renamed if isinstance(o, ActionStep)], renamed, 2, 0)
    assert one.operators == two.operators
    assert one.placeholders() == ("#r0", "#r1")


def test_negated_stream_predicate_becomes_a_test_before_its_action(tmp_path):
    dom = (DATA / "route_domain.pddl").read_text().replace(
        "(Route ?a - place ?r - route ?b - place))",
        "(Route ?a - place ?r - route ?b - place) (Blocked ?r - route))").replace(
        "(and (At ?a) (Route ?a ?r ?b))", "(and (At ?a) (Route ?a ?r ?b) (not (Blocked ?r)))")
    stream = (DATA / "route_stream.pddl").read_text().rstrip()[:-1] + \
        "  (:predicate (Blocked ?r) (and)))"
    for name, text in (("t_domain", dom), ("t_stream", stream)):
        (tmp_path / f"{name}.pddl").write_text(text)
    (tmp_path / "t_problem.pddl").write_text((DATA / "route_problem.pddl").read_text())
    sk = generate_skeletons(*task("t", tmp_path), k=1).skeletons[0]
    assert [str(o) for o in sk.operators] == ["find-route(a c) -> (#r0)", "not blocked(#r0)", "(go a #r0 c)"]


def test_pddlstream_kitchen_task_gives_its_operator_plan():
    sk = generate_skeletons(*task("kitchen"), k=1).skeletons[0]
    assert [o.name for o in sk.operators] == ["sample-grasp", "inverse-kinematics", "plan-base-motion",
                                              "move_base", "pick"]


def test_pick_domain_with_the_real_planner():
    report = generate_skeletons(*task("pick", PKG), k=50)
    first = report.skeletons[0]
    assert [o.name for o in first.operators] == [
        "sample-grasp-direction", "sample-grasp", "sample-base-position", "plan-free-motion",
        "move-free-base", "inverse-kinematics", "move-free-arm", "pick"]
    assert [str(a) for a in first.actions] == ["(move-free-base q0 #q0 #t0)",
                                               "(pick box1 p-box1 #g0 #q0 #a0 #t1)"]
    # The other skeleton moves box2 out of the way first; no other loopless plan exists.
    assert len(report.skeletons) == 2 and report.exhausted
    assert [a.action for a in report.skeletons[1].actions] == [
        "move-free-base", "pick", "move-free-base", "place", "move-free-base", "pick"]


def test_skeletons_command_json():
    out = subprocess.run([sys.executable, "-m", "treetamp.cli", "skeletons", "--builtin", "pick",
                          "-k", "1", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data[0]["actions"][1] == {"name": "pick", "args": ["box1", "p-box1", "#g0", "#q0", "#a0", "#t1"]}
    assert data[0]["operators"][0] == {"stream": "sample-grasp-direction", "inputs": ["box1"], "outputs": ["#d0"]}


def test_derive_one_pass_for_acyclic_axioms_equals_the_fixpoint():
    from treetamp.lang.ast import And, Atom, Axiom, Exists, Not, Param
    from treetamp.lang.semantics import FactIndex, Objects, derive

    objs = Objects((Param("a"), Param("b"), Param("c")), {})
    # listed out of order: C reads B, B reads A (negated)
    ax = (Axiom(Atom("c", ("?x",)), (Param("?x"),), And((Atom("b", ("?x",)), Atom("p", ("?x",))))),
          Axiom(Atom("b", ("?x",)), (Param("?x"),), And((Atom("q", ("?x",)), Not(Atom("a", ("?x",)))))),
          Axiom(Atom("a", ("?x",)), (Param("?x"),), Exists((Param("?y"),), Atom("r", ("?x", "?y")))))
    facts = FactIndex({("p", "a"), ("p", "b"), ("q", "a"), ("q", "b"), ("r", "a", "c")})
    got = derive(ax, facts, objs).all()
    assert ("a", "a") in got and ("b", "b") in got and ("c", "b") in got
    assert ("b", "a") not in got and ("c", "a") not in got
    # a recursive axiom (reach) still iterates to its fixpoint
    rec = (Axiom(Atom("reach", ("?x",)), (Param("?x"),),
                 Exists((Param("?y"),), And((Atom("edge", ("?y", "?x")), Atom("reach", ("?y",)))))),)
    f2 = FactIndex({("reach", "a"), ("edge", "a", "b"), ("edge", "b", "c")})
    assert {f for f in derive(rec, f2, objs).all() if f[0] == "reach"} == {("reach", "a"), ("reach", "b"), ("reach", "c")}
