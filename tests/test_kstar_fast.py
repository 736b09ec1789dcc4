"""The fast K* path (in-process translator, plancache) answers exactly what the plain
subprocess path answers, and the cache never serves a changed question."""
from __future__ import annotations

import os
import subprocess
import sys
import types
from pathlib import Path

import pytest

from treetamp.lang.pddl import load_domain, load_problem, parse_problem
from treetamp.lang.streams import load_streams
from treetamp.lang.writer import NameMap, domain_to_pddl, problem_to_pddl
from treetamp.skeleton import generate, kstar, plancache
from treetamp.skeleton.fdtranslate import translate_files
from treetamp.skeleton.generate import generate_skeletons
from treetamp.skeleton.goalform import guard_goal, needs_blind, used_axioms
from treetamp.skeleton.instantiate import instantiate, optimistic_problem

DATA = Path(__file__).parent / "data"
PKG = Path(__file__).parents[1] / "src" / "treetamp" / "data"


def pick_problem(boxes: int, placing: bool = False, graspable_goal: bool = True,
                 goal: str = "box0") -> str:
    """A pick scene's problem text: boxes on one table, the goal to hold one."""
    objects, facts = ["q0", "table1"], ["(BaseConf q0)", "(AtBase q0)", "(HandEmpty)",
                                        "(CanMove)", "(= (ManipCost) 1)", "(Surface table1)"]
    for i in range(boxes):
        b = f"box{i}"
        objects += [b, f"p-{b}"]
        if b != goal or graspable_goal:
            facts.append(f"(Graspable {b})")
        facts += [f"(Pose {b} p-{b})", f"(AtPose {b} p-{b})", f"(Supported {b} p-{b} table1)"]
        if placing:
            facts.append(f"(Placeable {b} table1)")
    return (f"(define (problem t{boxes})\n (:domain pick)\n (:objects {' '.join(objects)})\n"
            f" (:init {' '.join(facts)})\n (:goal (Holding {goal}))\n"
            " (:metric minimize (total-cost)))\n")


def planner_texts(domain, streams, problem) -> tuple[str, str, str]:
    """The domain and problem text generate_skeletons hands to K*, and its heuristic."""
    opt = instantiate(domain, streams, problem)
    names = NameMap()
    constants = {t.name: v for t, v in problem.numeric_init if not t.args}
    domain = used_axioms(domain, problem.goal)
    guarded, oproblem = guard_goal(domain, optimistic_problem(problem, opt))
    heuristic = "blind()" if needs_blind(domain) else kstar.DEFAULT_HEURISTIC
    return (domain_to_pddl(guarded, names, constants), problem_to_pddl(oproblem, guarded, names),
            heuristic)


def pick(boxes: int, **kw) -> tuple[str, str, str]:
    d = load_domain(PKG / "pick_domain.pddl")
    s = load_streams(PKG / "pick_stream.pddl", d)
    return planner_texts(d, s, parse_problem(pick_problem(boxes, **kw), d, "t", s))


def kitchen() -> tuple[str, str, str]:
    d = load_domain(DATA / "kitchen_domain.pddl")
    s = load_streams(DATA / "kitchen_stream.pddl", d)
    return planner_texts(d, s, load_problem(DATA / "kitchen_problem.pddl", d, s))


CASES = {
    "pick-1": lambda: pick(1), "pick-3": lambda: pick(3), "pick-6": lambda: pick(6),
    "pick-3-place": lambda: pick(3, placing=True),       # many plans: order and ties matter
    "kitchen-blind": kitchen,
    "pick-unsolvable": lambda: pick(3, graspable_goal=False),
}


@pytest.fixture
def cache_home(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("TREETAMP_NO_CACHE", raising=False)
    plancache.clear_memory()
    yield tmp_path / "treetamp" / "kstar"
    plancache.clear_memory()


def sas_subprocess(dom: str, prob: str, work: Path) -> bytes:
    (work / "d.pddl").write_text(dom)
    (work / "p.pddl").write_text(prob)
    translate = kstar._build_dir() / "translate" / "translate.py"
    subprocess.run([sys.executable, "-B", str(translate), "d.pddl", "p.pddl", "--sas-file",
                    "sub.sas"], cwd=work, check=True, capture_output=True)
    return (work / "sub.sas").read_bytes()


def test_in_process_translator_writes_the_same_output_sas(tmp_path):
    texts = {name: make() for name, make in CASES.items()}
    expected = {name: sas_subprocess(d, p, tmp_path) for name, (d, p, _) in texts.items()}
    # Twice over, in another order: no run may leave state that changes the next one.
    for name in [*texts, *reversed(texts)]:
        d, p, _ = texts[name]
        (tmp_path / "d.pddl").write_text(d)
        (tmp_path / "p.pddl").write_text(p)
        translate_files(kstar._build_dir() / "translate", tmp_path / "d.pddl",
                        tmp_path / "p.pddl", tmp_path / "in.sas")
        assert (tmp_path / "in.sas").read_bytes() == expected[name], name


@pytest.mark.parametrize("name", list(CASES))
def test_fast_path_returns_what_the_subprocess_path_returns(name, cache_home):
    dom, prob, heuristic = CASES[name]()
    k = 20
    plain = kstar.top_k_subprocess(dom, prob, k, heuristic=heuristic)
    first = kstar.top_k(dom, prob, k, heuristic=heuristic)
    again = kstar.top_k(dom, prob, k, heuristic=heuristic)
    assert not first.cached and again.cached
    for got in (first, again):
        assert got.plans == plain.plans and got.exhausted == plain.exhausted
    if name == "pick-unsolvable":
        assert plain.plans == () and plain.exhausted
    else:
        assert plain.plans
    if name == "pick-3-place":
        # Pick the target, or set one or both others aside first (in either order): a box is
        # never picked up again where it was just set down, nor set down where it was just
        # picked up (the Released and Taken guards), so the space ends at five.
        assert len(plain.plans) == 5 and plain.exhausted and len({p.cost for p in plain.plans}) > 1


def test_skeletons_are_the_same_on_the_subprocess_path(cache_home, monkeypatch, tmp_path):
    # Without the guards against shuffling a box (not picked up again where it was just set
    # down, nor set down where it was just picked up), K* returns place-and-pick-again loops
    # that the builder rejects: the doubling loop runs.
    text = (PKG / "pick_domain.pddl").read_text().replace("(not (Released ?o))", "")
    text = text.replace("(not (Taken ?p))", "")
    (tmp_path / "loops.pddl").write_text(text)
    d = load_domain(tmp_path / "loops.pddl")
    s = load_streams(PKG / "pick_stream.pddl", d)
    problem = parse_problem(pick_problem(3, placing=True), d, "t", s)
    fast = generate_skeletons(d, s, problem, k=10)
    monkeypatch.setattr(generate, "top_k", kstar.top_k_subprocess)
    plain = generate_skeletons(d, s, problem, k=10)
    assert [(sk.operators, sk.cost) for sk in fast.skeletons] == \
        [(sk.operators, sk.cost) for sk in plain.skeletons]
    assert fast.planner_calls > 1        # the doubling loop, with output.sas reused
    assert (fast.planner_calls, fast.plans_seen, fast.exhausted, fast.rejected) == \
        (plain.planner_calls, plain.plans_seen, plain.exhausted, plain.rejected)


def test_the_problem_name_never_reaches_the_planner(tmp_path):
    dom, prob, _ = pick(3)
    renamed = prob.replace(f"(problem {prob.split('(problem ')[1].split(')')[0]})",
                           "(problem another-name)", 1)
    assert renamed != prob
    assert sas_subprocess(dom, prob, tmp_path) == sas_subprocess(dom, renamed, tmp_path)


def test_the_cache_never_serves_a_changed_question(cache_home, monkeypatch):
    dom, prob, h = pick(3)
    base = kstar.top_k(dom, prob, 5, heuristic=h)
    assert not base.cached and kstar.top_k(dom, prob, 5, heuristic=h).cached
    changed = {
        "one more box": (dom, pick(4)[1], 5, h),
        "another goal": (*pick(3, goal="box1")[:2], 5, h),
        "placing allowed": (dom, pick(3, placing=True)[1], 5, h),
        "another domain": (dom.replace("(handempty)", "(handempty) ", 1), prob, 5, h),
        "another k": (dom, prob, 6, h),
        "another heuristic": (dom, prob, 5, "blind()"),
    }
    for why, (d, p, k, heur) in changed.items():
        assert (d, p, k, heur) != (dom, prob, 5, h), why
        got = kstar.top_k(d, p, k, heuristic=heur)
        assert not got.cached, why
        assert got.plans == kstar.top_k_subprocess(d, p, k, heuristic=heur).plans, why
    # Another planner build: nothing stored under the old one may be served.
    monkeypatch.setattr(kstar, "planner_id", lambda: "kstar-planner 0.0-other")
    assert not kstar.top_k(dom, prob, 5, heuristic=h).cached


def test_disk_cache_survives_the_process_and_a_bad_file_is_a_miss(cache_home):
    dom, prob, h = pick(1)
    first = kstar.top_k(dom, prob, 3, heuristic=h)
    files = list(cache_home.glob("*.json"))
    assert len(files) == 1
    plancache.clear_memory()                     # as a fresh process would start
    hit = kstar.top_k(dom, prob, 3, heuristic=h)
    assert hit.cached and hit.plans == first.plans
    plancache.clear_memory()
    files[0].write_text('{"key": "not this one", "plans": [], "exhausted": true, "output": ""}')
    again = kstar.top_k(dom, prob, 3, heuristic=h)
    assert not again.cached and again.plans == first.plans
    plancache.clear_memory()
    files[0].write_text("{truncated")
    assert not kstar.top_k(dom, prob, 3, heuristic=h).cached


def test_no_cache_switch(cache_home, monkeypatch):
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    dom, prob, h = pick(1)
    kstar.top_k(dom, prob, 3, heuristic=h)
    assert not kstar.top_k(dom, prob, 3, heuristic=h).cached
    assert not cache_home.exists()


def test_translator_modules_stay_out_of_sys_modules(tmp_path):
    # Names the translator uses for its own modules; someone else's must survive a call.
    mine = types.ModuleType("options")
    sys.modules["options"] = mine
    try:
        dom, prob, _ = pick(1)
        (tmp_path / "d.pddl").write_text(dom)
        (tmp_path / "p.pddl").write_text(prob)
        translate_files(kstar._build_dir() / "translate", tmp_path / "d.pddl",
                        tmp_path / "p.pddl", tmp_path / "o.sas")
        assert sys.modules["options"] is mine
        assert not {"translate", "pddl_parser", "sas_tasks", "split_rules"} & set(sys.modules)
    finally:
        del sys.modules["options"]


def test_a_translator_error_is_a_planner_error(cache_home):
    dom, prob, h = pick(1)
    bad = prob.replace("(:goal (holding box0))", "(:goal (and (nosuchpredicate) (holding box0)))")
    assert bad != prob
    for call in (kstar.top_k, kstar.top_k_subprocess):
        with pytest.raises(kstar.PlannerError):
            call(dom, bad, 3, heuristic=h)


def test_the_planner_sees_the_same_text_whatever_the_hash_seed():
    # Placeholder numbers once followed set order, so each process asked K* another question
    # (and equal-cost skeletons came in another order): no cache could hit across processes.
    code = ("import hashlib, sys; sys.path.insert(0, sys.argv[1]); from test_kstar_fast import "
            "pick; print(hashlib.sha256(repr(pick(3, placing=True)).encode()).hexdigest())")
    outs = {subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent)],
                           capture_output=True, text=True, check=True,
                           env={**os.environ, "PYTHONHASHSEED": seed}).stdout
            for seed in ("1", "2", "3")}
    assert len(outs) == 1


def test_disk_cache_stays_bounded(cache_home, monkeypatch):
    monkeypatch.setattr(plancache, "DISK_ENTRIES", 3)
    for i in range(6):
        plancache.put(f"{i:064x}", {"plans": [], "exhausted": True, "output": ""})
    assert 1 <= len(list(cache_home.glob("*.json"))) <= 3


def test_a_translator_that_cannot_load_falls_back_to_its_script(cache_home, monkeypatch):
    from treetamp.skeleton import fdtranslate

    calls = []

    def broken(*args):
        calls.append(args)
        raise fdtranslate.TranslatorUnavailable("no")
    monkeypatch.setattr(fdtranslate, "translate_files", broken)
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    dom, prob, h = pick(1)
    assert kstar.top_k(dom, prob, 3, heuristic=h).plans == \
        kstar.top_k_subprocess(dom, prob, 3, heuristic=h).plans
    assert calls


@pytest.mark.parametrize("name", ["pick_domain.pddl", "stack_domain.pddl", "kitchen_domain.pddl"])
def test_the_robot_domains_universal_deletes_range_over_one_variable(name):
    # FD's translator grounds a universal effect over every tuple of objects: with two
    # variables a tower of 5 boxes (150 objects) spent 5.6 of 5.9 s translating, 0.4 s with one.
    from treetamp.lang.ast import ForallEffect, subeffects
    from treetamp.tasks import get_task
    from treetamp.tasks.robot import base_files, stack_files, task_files
    domain = {"pick_domain.pddl": lambda: base_files()[0],
              "stack_domain.pddl": lambda: stack_files()[0],
              "kitchen_domain.pddl": lambda: task_files(get_task("kitchen"), stacks=True)[0]}[name]()
    foralls = [e for a in domain.actions for e in subeffects(a.effects)
               if isinstance(e, ForallEffect)]
    assert foralls and all(len(e.params) == 1 for e in foralls)


@pytest.mark.parametrize("name", ["pick-3-place", "kitchen-blind", "pick-unsolvable"])
def test_the_satisficing_search_gives_one_plan_k_star_accepts(name, cache_home):
    """one_plan: a plan of the same task from the same build (its replay through our
    semantics is the builder's job): K*'s cheapest cost bounds it from below, and an
    unsolvable task gives no plan and no error."""
    dom, prob, heuristic = CASES[name]()
    got = kstar.one_plan(dom, prob, timeout_s=60)
    best = kstar.top_k(dom, prob, 1, timeout_s=60, heuristic=heuristic)
    if not best.plans:
        assert got.plans == ()
        return
    (plan,) = got.plans
    assert plan.cost >= best.plans[0].cost and plan.actions
    assert not any(a[0].startswith("__") for a in plan.actions)   # the goal operator is not an action
    assert len(plan.actions) == len(got.plans[0].actions) and plan.cost == len(plan.actions)  # unit costs
    assert kstar.one_plan(dom, prob, timeout_s=60).cached                 # answered from the cache


def test_a_targeted_question_with_a_long_plan_is_answered_by_the_satisficing_search(monkeypatch):
    """generate_skeletons(cheapest_only=True): the satisficing plan alone when it is longer
    than TARGETED_PLAN_MAX actions (K* never asked), K* as before when it is short."""
    d = load_domain(PKG / "pick_domain.pddl")
    s = load_streams(PKG / "pick_stream.pddl", d)
    prob = parse_problem(pick_problem(3, placing=True), d, "t", s)
    asked = []
    real = generate.top_k
    monkeypatch.setattr(generate, "top_k", lambda *a, **k: asked.append(1) or real(*a, **k))
    short = generate_skeletons(d, s, prob, k=3, cheapest_only=True)
    assert asked and not short.satisficed and short.skeletons
    asked.clear()
    monkeypatch.setattr(generate, "TARGETED_PLAN_MAX", 0)
    long = generate_skeletons(d, s, prob, k=3, cheapest_only=True)
    assert not asked and long.satisficed and len(long.skeletons) == 1
    assert len(long.skeletons[0].actions) >= len(short.skeletons[0].actions)
