"""Constructs from PDDLStream's own example files that PDDLStream accepts, written small.

Two are lax and read with a warning: a stream-file `(:function HEAD)` without its domain
facts, and a cost function the domain uses without declaring it. The mistakes next to them
(two arities, an empty `(:function)`, ...) stay errors with file, line and column.
"""
from __future__ import annotations

import pytest

from treetamp.errors import InputError
from treetamp.lang.ast import FuncTerm, Increase, Param
from treetamp.lang.pddl import parse_domain, parse_problem
from treetamp.lang.streams import parse_streams
from treetamp.lang.writer import domain_to_pddl

# A belief-space domain whose move cost takes no arguments and needs no stream inputs.
BELIEF_DOMAIN = """(define (domain belief)
  (:predicates (Loc ?l) (At ?l) (Step ?l1 ?l2))
  (:functions (StepCost) (LookCost ?l))
  (:action step :parameters (?l1 ?l2)
    :precondition (and (Step ?l1 ?l2) (At ?l1))
    :effect (and (At ?l2) (not (At ?l1)) (increase (total-cost) (StepCost))))
  (:action look :parameters (?l)
    :precondition (At ?l)
    :effect (increase (total-cost) (LookCost ?l))))
"""
BELIEF_STREAMS = """(define (stream belief)
  (:function (StepCost))
  (:function (LookCost ?l)
    (and (Loc ?l)))
  (:predicate (Blocked ?l))
  (:stream next :inputs (?l1) :domain (Loc ?l1) :outputs (?l2)
    :certified (and (Loc ?l2) (Step ?l1 ?l2))))
"""

# A navigation domain that pays (Dist ?r ?a ?b) per move and never declares Dist.
NAV_DOMAIN = """(define (domain nav)
  (:requirements :strips)
  (:predicates (Conf ?r ?q) (AtConf ?r ?q) (Motion ?r ?a ?b))
  (:action move :parameters (?r ?a ?b)
    :precondition (and (Motion ?r ?a ?b) (AtConf ?r ?a))
    :effect (and (AtConf ?r ?b) (not (AtConf ?r ?a))
                 (increase (total-cost) (Dist ?r ?a ?b))))
  (:action jump :parameters (?r ?a ?b)
    :precondition (and (Conf ?r ?a) (Conf ?r ?b) (AtConf ?r ?a))
    :effect (and (AtConf ?r ?b) (not (AtConf ?r ?a))
                 (increase (total-cost) (Dist ?r ?a ?b)))))
"""
NAV_STREAMS = """(define (stream nav)
  (:function (Dist ?r ?q1 ?q2)
    (and (Conf ?r ?q1) (Conf ?r ?q2)))
  (:stream motion :inputs (?r ?q1 ?q2) :domain (and (Conf ?r ?q1) (Conf ?r ?q2))
    :outputs (?t) :certified (Motion ?r ?q1 ?q2)))
"""


def error_of(call) -> InputError:
    with pytest.raises(InputError) as e:
        call()
    return e.value


# -- (:function HEAD) without domain facts ---------------------------------------------------

def test_stream_function_without_domain_reads_as_empty_conjunction_with_a_warning():
    d = parse_domain(BELIEF_DOMAIN, "belief.pddl")
    s = parse_streams(BELIEF_STREAMS, "stream.pddl", d)
    assert [(f.head, f.domain) for f in s.functions][0] == (FuncTerm("stepcost"), ())
    assert s.functions[1].head == FuncTerm("lookcost", ("?l",)) and len(s.functions[1].domain) == 1
    assert s.predicates[0].head.predicate == "blocked" and s.predicates[0].domain == ()
    assert s.warnings == (
        "stream.pddl:2:3: warning: :function 'stepcost' has no domain facts; read as '(and)' (no condition)",
        "stream.pddl:5:3: warning: :predicate 'blocked' has no domain facts; read as '(and)' (no condition)")
    assert [x.name for x in s.streams] == ["next"]
    assert d.warnings == ()


def test_stream_file_without_lax_constructs_has_no_warnings():
    d = parse_domain(NAV_DOMAIN, "nav.pddl")
    assert parse_streams(NAV_STREAMS, "stream.pddl", d).warnings == ()


@pytest.mark.parametrize("section, where, words", [
    ("(:function)", (2, 3), "found nothing after :function"),
    ("(:predicate)", (2, 3), "found nothing after :predicate"),
    ("(:function (StepCost) (and) (Loc ?l))", (2, 31), "1 more item(s) after the domain"),
    ("(:function () (and))", (2, 14), "expected a function name in the head, found '()'"),
    ("(:function StepCost)", (2, 14), "expected the head, such as (Dist ?q1 ?q2) in parentheses"),
    ("(:function (StepCost ?x) (Loc ?y))", (2, 33), "undeclared variable '?y'"),
])
def test_malformed_stream_function_is_an_error_with_its_position(section, where, words):
    d = parse_domain(BELIEF_DOMAIN, "belief.pddl")
    text = f"(define (stream s)\n  {section})"
    e = error_of(lambda: parse_streams(text, "s.pddl", d))
    assert (e.line, e.column) == where and words in e.message, str(e)
    assert str(e).startswith(f"s.pddl:{where[0]}:{where[1]}: error:")


def test_stream_function_must_keep_the_domains_arity():
    d = parse_domain(BELIEF_DOMAIN, "belief.pddl")
    text = "(define (stream s)\n  (:function (LookCost ?l ?m) (and (Loc ?l) (Loc ?m))))"
    e = error_of(lambda: parse_streams(text, "s.pddl", d))
    assert (e.line, e.column) == (2, 15)
    assert "function 'lookcost' takes 1 argument(s) in the domain, found 2" in e.message
    text = "(define (stream s)\n  (:function (F ?a)) (:function (F ?a ?b) (and)))"
    e = error_of(lambda: parse_streams(text, "s.pddl"))
    assert (e.line, e.column) == (2, 34) and "'f' takes 1 argument(s) in this file, found 2" in e.message


# -- a cost function the domain uses without declaring ------------------------------------

def test_undeclared_cost_function_is_declared_by_its_use_with_a_warning():
    d = parse_domain(NAV_DOMAIN, "nav.pddl")
    assert d.functions["dist"] == (Param("?x0"), Param("?x1"), Param("?x2"))
    move = d.action("move")
    assert [e.amount for e in move.effects if isinstance(e, Increase)] == [FuncTerm("dist", ("?r", "?a", "?b"))]
    assert d.warnings == ("nav.pddl:7:42: warning: function 'dist' is not declared in (:functions ...); "
                          "declared with 3 argument(s), as used here",)
    s = parse_streams(NAV_STREAMS, "stream.pddl", d)
    assert s.functions[0].head == FuncTerm("dist", ("?r", "?q1", "?q2"))
    p = parse_problem("(define (problem p) (:domain nav) (:objects r a b)\n"
                      " (:init (Conf r a) (AtConf r a) (= (Dist r a b) 2.5)) (:goal (AtConf r b)))", d, "p.pddl", s)
    assert p.numeric_init == ((FuncTerm("dist", ("r", "a", "b")), 2.5),)
    # The planner's copy pays the optimistic 1 and reads back without a warning.
    again = parse_domain(domain_to_pddl(d), "written")
    assert "(increase (total-cost) 1)" in domain_to_pddl(d) and again.warnings == ()


def test_undeclared_function_used_with_two_arities_is_an_error():
    text = NAV_DOMAIN.replace("(increase (total-cost) (Dist ?r ?a ?b)))))", "(increase (total-cost) (Dist ?a ?b)))))")
    e = error_of(lambda: parse_domain(text, "nav.pddl"))
    assert (e.line, e.column) == (11, 42)
    assert e.message == ("function 'dist' takes 3 argument(s) (as first used, undeclared, at line 7, "
                         "column 42), found 2")


def test_undeclared_function_named_like_a_predicate_is_an_error():
    text = NAV_DOMAIN.replace("(Dist ?r ?a ?b))))\n  (:action jump", "(Conf ?r ?b))))\n  (:action jump")
    e = error_of(lambda: parse_domain(text, "nav.pddl"))
    assert (e.line, e.column) == (7, 42) and "'conf' is a predicate, not a function" in e.message


def test_declared_function_keeps_its_arity_and_problems_stay_strict():
    text = ("(define (domain d) (:predicates (p ?x)) (:functions (Cost ?x) - number)\n"
            " (:action a :parameters (?x) :precondition (p ?x)\n"
            "  :effect (increase (total-cost) (Cost ?x ?x))))")
    e = error_of(lambda: parse_domain(text, "d.pddl"))
    assert (e.line, e.column) == (3, 35) and e.message == "function 'cost' takes 1 argument(s), found 2"
    d = parse_domain(text.replace("(Cost ?x ?x)", "(Cost ?x)"), "d.pddl")
    e = error_of(lambda: parse_problem("(define (problem p) (:domain d) (:objects o)\n"
                                       " (:init (p o) (= (Other o) 1)) (:goal (p o)))", d, "p.pddl"))
    assert (e.line, e.column) == (2, 19) and "undeclared function 'other'" in e.message


# -- forms that were already accepted -------------------------------------------------------

def test_functions_without_number_type_fluents_and_empty_outputs():
    d = parse_domain("(define (domain d) (:predicates (q ?x) (r ?x) (atpose ?x))\n"
                     " (:functions (Cost) (Dist ?q1 ?q2))\n"
                     " (:action a :parameters (?x ?y) :precondition (q ?x)\n"
                     "  :effect (increase (total-cost) (Dist ?x ?y))))", "d.pddl")
    assert d.functions["cost"] == () and len(d.functions["dist"]) == 2 and d.warnings == ()
    s = parse_streams("(define (stream s)\n"
                      " (:stream t :inputs (?x) :domain (q ?x) :outputs () :certified (r ?x))\n"
                      " (:stream m :inputs (?x) :domain (q ?x) :fluents (atpose) :outputs (?y)\n"
                      "  :certified (q ?y)))", "s.pddl", d)
    assert s.stream("t").outputs == () and s.stream("t").is_test
    assert s.stream("m").fluents == ("atpose",) and not s.stream("m").is_test
    assert s.warnings == ()


def test_check_prints_stream_file_warnings(tmp_path, capsys):
    from treetamp.cli import main

    d = tmp_path / "d.pddl"
    d.write_text("(define (domain d) (:predicates (p ?x)) (:action a :parameters (?x) "
                 ":precondition (p ?x) :effect (not (p ?x))))")
    s = tmp_path / "s.pddl"
    s.write_text("(define (stream s) (:function (MoveCost)))")
    assert main(["check", str(d), str(s)]) == 0
    err = capsys.readouterr().err
    assert "s.pddl:1:20: warning" in err and "movecost" in err
