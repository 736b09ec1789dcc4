"""The language readers on hand-made files with known contents and known mistakes."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from treetamp.errors import InputError
from treetamp.lang.ast import And, Exists, ForallEffect, FuncTerm, Imply, Increase, Literal, Not, Or, When
from treetamp.lang.pddl import load_domain, load_problem, parse_domain
from treetamp.lang.streams import load_streams, parse_streams
from treetamp.lang.writer import NameMap, domain_to_pddl, problem_to_pddl

DATA = Path(__file__).parent / "data"
PKG = Path(__file__).parents[1] / "src" / "treetamp" / "data"


def kitchen():
    d = load_domain(DATA / "kitchen_domain.pddl")
    s = load_streams(DATA / "kitchen_stream.pddl", d)
    p = load_problem(DATA / "kitchen_problem.pddl", d, s)
    return d, s, p


def test_pddlstream_style_domain_parses_with_lax_warnings():
    d, s, p = kitchen()
    assert [a.name for a in d.actions] == ["move_base", "pick", "clean", "wipe-all"]
    assert {c.name for c in d.constants} == {"@sink", "@stove"}
    assert d.functions["movecost"] == d.functions["movecost"] and len(d.functions["movecost"]) == 1
    move = d.action("move_base")
    cost = [e for e in move.effects if isinstance(e, Increase)][0]
    assert cost.amount == FuncTerm("movecost", ("?t",))
    clean = d.action("clean")
    kinds = {type(x) for x in clean.precondition.parts}
    assert Or in kinds and Imply in kinds
    assert any(isinstance(e, When) for e in clean.effects)
    assert isinstance(d.action("wipe-all").effects[0], ForallEffect)
    assert [ax.head.predicate for ax in d.axioms] == ["on", "holding", "unsafebtraj"]
    assert isinstance(d.axioms[0].body, Exists)
    # Undeclared requirements are warned about, as PDDLStream accepts such domains.
    assert any(":derived-predicates" in w for w in d.warnings)


def test_stream_file_sections():
    d, s, p = kitchen()
    ik = s.stream("inverse-kinematics")
    assert ik.inputs == ("?a", "?o", "?p", "?g") and ik.outputs == ("?q", "?t")
    assert [a.predicate for a in ik.certified] == ["bconf", "traj", "kin"]
    assert s.stream("plan-base-motion").fluents == ("atpose",)
    assert s.stream("test-cfree").is_test
    assert s.functions[0].head == FuncTerm("movecost", ("?t",))
    assert s.predicates[0].head.predicate == "trajposecollision"
    assert s.rules[0].certified[0].predicate == "safe"


def test_problem_reads_numeric_init_and_metric():
    d, s, p = kitchen()
    assert p.numeric_init == ((FuncTerm("pickcost"), 1.0),)
    assert p.metric == ("minimize", FuncTerm("total-cost"))
    assert ("graspable", ("cup",)) in [(a.predicate, a.args) for a in p.init]


def test_typed_parameters():
    d = load_domain(DATA / "route_domain.pddl")
    go = d.action("go")
    assert [(x.name, x.type) for x in go.params] == [("?a", "place"), ("?r", "route"), ("?b", "place")]
    assert d.types == {"place": "object", "route": "object"}


def test_written_domain_reparses_to_the_same_structure():
    d, s, p = kitchen()
    names = NameMap()
    text = domain_to_pddl(d, names, {"pickcost": 1})
    again = parse_domain(text, "written")
    assert [a.name for a in again.actions] == [a.name for a in d.actions]
    assert [a.params for a in again.actions] == [a.params for a in d.actions]
    assert again.axioms[1].body == d.axioms[1].body
    assert "n-_sink" in text            # '@sink' written as a plain identifier
    assert names.reverse("n-_sink") == "@sink"
    assert "(:init" in problem_to_pddl(p, d, names)


def error_of(text: str, reader=parse_domain) -> InputError:
    with pytest.raises(InputError) as e:
        reader(text, "bad.pddl")
    return e.value


def test_unbalanced_parenthesis_points_at_the_open_one():
    e = error_of("(define (domain d)\n  (:predicates (p ?x)\n")
    assert (e.line, e.column) == (2, 3)
    assert "never closed" in e.message and str(e).startswith("bad.pddl:2:3: error:")
    e = error_of("(define (domain d)))")
    assert "without a matching" in e.message and e.column == 20


def test_unknown_keyword():
    e = error_of("(define (domain d)\n  (:predicates (p))\n  (:actoin a :parameters () :effect (p)))")
    assert e.line == 3 and "':actoin'" in e.message and ":action" in e.message
    e = error_of("(define (domain d) (:predicates (p))\n (:action a :parameter () :effect (p)))")
    assert e.line == 2 and "':parameter'" in e.message


def test_action_with_undeclared_predicate_and_wrong_arity():
    e = error_of("(define (domain d) (:predicates (p ?x))\n (:action a :parameters (?x)\n"
                 "  :precondition (q ?x) :effect (p ?x)))")
    assert (e.line, e.column) == (3, 18) and "undeclared predicate 'q'" in e.message
    e = error_of("(define (domain d) (:predicates (p ?x))\n (:action a :parameters (?x ?y)\n"
                 "  :precondition (p ?x ?y) :effect (p ?x)))")
    assert e.line == 3 and "takes 1 argument(s), found 2" in e.message
    e = error_of("(define (domain d) (:predicates (p ?x))\n (:action a :parameters (?x)\n"
                 "  :effect (p ?z)))")
    assert e.line == 3 and "undeclared variable '?z'" in e.message


def test_stream_certified_with_undeclared_variable():
    text = ("(define (stream s)\n  (:stream sample\n    :inputs (?o)\n    :domain (Obj ?o)\n"
            "    :outputs (?g)\n    :certified (Grasp ?o ?h)))")
    e = error_of(text, lambda t, f: parse_streams(t, f))
    assert (e.line, e.column) == (6, 26)
    assert "undeclared variable '?h'" in e.message and "?g" in e.message and "?o" in e.message


def test_stream_arity_must_match_the_domain():
    d = load_domain(PKG / "pick_domain.pddl")
    text = "(define (stream s) (:stream a :inputs (?o) :domain (Graspable ?o ?o) :outputs (?d) :certified (GraspDir ?o ?d)))"
    e = error_of(text, lambda t, f: parse_streams(t, f, d))
    assert "'graspable' takes 1 argument(s), found 2" in e.message


def test_check_command_exit_status_and_message(tmp_path):
    bad = tmp_path / "bad.pddl"
    bad.write_text("(define (domain d)\n  (:predicates (p ?x)\n")
    cmd = [sys.executable, "-m", "treetamp.cli", "check"]
    out = subprocess.run(cmd + [str(bad)], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip() == f"{bad}:2:3: error: unbalanced parenthesis: '(' opened here is never closed"
    assert "Traceback" not in out.stderr
    ok = subprocess.run(cmd + [str(PKG / "pick_domain.pddl"), str(PKG / "pick_stream.pddl"),
                               str(PKG / "pick_problem.pddl")], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    assert ok.stdout.count(": ok") == 3
