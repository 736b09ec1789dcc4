"""Faults around skeletons end cleanly (issue 21): K* past the budget, a goal that holds at
the start, corrupt cache entries, and what killed processes leave behind."""
from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from treetamp.engine import make_problem, solve
from treetamp.engine.skeletons import SkeletonSource
from treetamp.engine.tiers import Tiers
from treetamp.skeleton import generate, kstar, plancache

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
sys.path.insert(0, str(EXAMPLES))
import blocks2d  # noqa: E402


@pytest.fixture
def cache_home(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.delenv("TREETAMP_NO_CACHE", raising=False)
    plancache.clear_memory()
    yield tmp_path / "cache" / "treetamp" / "kstar"
    plancache.clear_memory()


LINE_DOMAIN = """
(define (domain line)
  (:requirements :strips :negative-preconditions)
  (:predicates (Block ?b) (Pose ?b ?p) (AtPose ?b ?p) (Holding ?b) (HandEmpty) (Goal ?b ?p)
               (Placed ?b))
  (:action pick :parameters (?b ?p)
    :precondition (and (Block ?b) (AtPose ?b ?p) (HandEmpty))
    :effect (and (Holding ?b) (not (AtPose ?b ?p)) (not (HandEmpty))))
  (:action place :parameters (?b ?p)
    :precondition (and (Holding ?b) (Goal ?b ?p))
    :effect (and (AtPose ?b ?p) (HandEmpty) (Placed ?b) (not (Holding ?b)))))
"""
LINE_STREAMS = """
(define (stream line)
  (:stream spot :inputs (?b) :domain (Block ?b) :outputs (?p)
    :certified (and (Pose ?b ?p) (Goal ?b ?p))))
"""


def line_problem(placed: bool = False):
    a = np.array([0.0])
    init = [("Block", "a"), ("Pose", "a", a), ("AtPose", "a", a), ("HandEmpty",)]
    init += [("Placed", "a")] if placed else []

    def spot(b):
        for x in (3.0, 4.0):
            yield (np.array([x]),)
    return make_problem(LINE_DOMAIN, LINE_STREAMS, init, ("Placed", "a"), {"spot": spot})


LAMPS_DOMAIN = """
(define (domain lamps) (:requirements :strips :negative-preconditions)
  (:predicates (On ?l) (Next ?a ?b) (Lamp ?l))
  (:action both-off :parameters (?a ?b)
    :precondition (and (Next ?a ?b) (On ?a) (On ?b)) :effect (and (not (On ?a)) (not (On ?b))))
  (:action both-on :parameters (?a ?b)
    :precondition (and (Next ?a ?b) (not (On ?a)) (not (On ?b))) :effect (and (On ?a) (On ?b)))
  (:action left-off :parameters (?a ?b)
    :precondition (and (Next ?a ?b) (On ?a) (not (On ?b))) :effect (and (not (On ?a)) (On ?b)))
  (:action left-on :parameters (?a ?b)
    :precondition (and (Next ?a ?b) (not (On ?a)) (On ?b)) :effect (and (On ?a) (not (On ?b)))))
"""


def lamps(n: int):
    """All lamps on, each press toggling two neighbours: no plan for an odd n, and K* needs
    seconds to prove it for n = 17 (2^17 states, blind search over a split goal guard)."""
    init = [("Lamp", f"l{i}") for i in range(n)] + [("Next", f"l{i}", f"l{i + 1}") for i in range(n - 1)]
    return make_problem(LAMPS_DOMAIN, None, init, ("and",) + tuple(("On", f"l{i}") for i in range(n)), {})


def plain(x):
    """A plan argument as comparable data (arrays, tuples and objects of arrays as lists)."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (tuple, list)):
        return [plain(v) for v in x]
    if isinstance(x, dict):
        return [plain(kv) for kv in sorted(x.items(), key=lambda kv: repr(kv[0]))]
    if hasattr(x, "__dict__"):
        return [type(x).__name__, plain(sorted(vars(x).items()))]
    return x


def plan_of(sol) -> tuple:
    return sol.solved, sol.stop_reason, plain([(a.name, a.args) for a in sol.plan or ()])


# --- 1. K* past the budget -------------------------------------------------------------

def test_kstar_past_the_budget_is_a_time_answer_not_an_exception(monkeypatch):
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    t = time.monotonic()
    sol = solve(lamps(17), seed=0, time_limit=1.0)
    took = time.monotonic() - t
    assert not sol.solved and sol.stop_reason == "time"
    assert took < 2.0


SLOW_DOMAIN = """(define (domain hops) (:requirements :strips)
  (:predicates (obj ?x) (at ?x) (link ?x ?y) (done))
  (:action hop :parameters (?a ?b ?c ?d)
    :precondition (and (obj ?a) (obj ?b) (obj ?c) (obj ?d) (at ?a))
    :effect (and (at ?d) (not (at ?a))))
  (:action finish :parameters (?a) :precondition (and (at ?a) (link ?a ?a)) :effect (done)))"""


def slow_problem(n: int) -> str:
    """n^4 groundings of `hop`: 20 objects keep the translator busy for ~20 s."""
    objs = " ".join(f"o{i}" for i in range(n))
    init = " ".join(f"(obj o{i})" for i in range(n))
    return (f"(define (problem p) (:domain hops) (:objects {objs})\n"
            f"  (:init {init} (at o0) (link o{n - 1} o{n - 1}))\n  (:goal (done)))")


def test_the_in_process_translation_stops_at_the_deadline(monkeypatch):
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    t = time.monotonic()
    with pytest.raises(kstar.PlannerTimeout, match="translating"):
        kstar.top_k(SLOW_DOMAIN, slow_problem(20), 1, timeout_s=0.3, heuristic="blind()")
    assert time.monotonic() - t < 1.0
    assert not {"translate", "options", "pddl_parser", "sas_tasks"} & set(sys.modules)
    # The translator is sound after the interruption: the next call answers as the script does.
    small = slow_problem(3)
    assert kstar.top_k(SLOW_DOMAIN, small, 2, heuristic="blind()").plans == \
        kstar.top_k_subprocess(SLOW_DOMAIN, small, 2, heuristic="blind()").plans
    import signal
    assert signal.getitimer(signal.ITIMER_VIRTUAL) == (0.0, 0.0)
    assert signal.getsignal(signal.SIGVTALRM) == signal.SIG_DFL


def test_a_planner_timeout_after_the_first_answer_ends_with_time(monkeypatch):
    """blocks2d's `blocked` needs a second K* answer; that call running out of time (as on a
    loaded core) ends the solve with "time", not PlannerError."""
    calls = []
    real = subprocess.run

    def slow_after_first(cmd, *args, **kw):
        if Path(cmd[0]).name == "downward":
            calls.append(kw["timeout"])
            if len(calls) > 1:             # what subprocess.run raises past its timeout
                raise subprocess.TimeoutExpired(cmd, kw["timeout"])
        return real(cmd, *args, **kw)
    monkeypatch.setattr(subprocess, "run", slow_after_first)
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    sol = solve(blocks2d.problem("blocked", 0)[0], seed=0, time_limit=10)
    assert len(calls) == 2
    assert not sol.solved and sol.stop_reason == "time"


def test_the_search_says_time_when_its_source_ran_out_of_budget():
    from treetamp.search.mcts import search
    from treetamp.search.policies import RandomPolicy

    class Ended(list):
        budget_ended = True
    runner = type("R", (), {"root_state": lambda self: None, "decision": lambda self, s: None})()
    for source, why in ((Ended(), "time"), ([], "exhausted")):
        r = search(source, runner, RandomPolicy(), np.random.default_rng(0), time_limit=5)
        assert not r.solved and r.stop_reason == why


def test_each_planner_call_gets_at_most_what_is_left(monkeypatch):
    seen = []
    real = generate.top_k
    monkeypatch.setattr(generate, "top_k", lambda *a, **kw: seen.append(kw["timeout_s"]) or real(*a, **kw))
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    prob = line_problem()
    src = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 160, 8, 60.0,
                         deadline=time.monotonic() + 0.5)
    src.plan_round()
    assert seen and all(0 < s <= 0.5 for s in seen)
    assert not src.budget_ended
    # Past the deadline nothing is planned (and nothing raises): the budget ended it.
    late = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 160, 8, 60.0,
                          deadline=time.monotonic() - 1.0)
    n = len(seen)
    assert late.plan_round() and not late.ready() and late.budget_ended
    assert len(seen) == n + 1 and seen[-1] <= 0
    assert not late.plan_round() and list(late) == []


def test_a_cached_answer_is_served_with_no_time_left(cache_home):
    prob = line_problem()
    warm = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 160, 8, 60.0)
    warm.plan_round()
    late = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 160, 8, 60.0,
                          deadline=time.monotonic() - 1.0)
    late.plan_round()
    assert late.ready() == warm.ready() > 0 and not late.budget_ended


def test_a_later_tier_shares_the_first_tiers_deadline():
    prob = line_problem()
    first = SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 5, 8, 60.0,
                           deadline=time.monotonic() + 30.0)
    tiers = Tiers([first, lambda: SkeletonSource(prob, prob.pddl, (), frozenset(), 5, 5, 8, 600.0)],
                  need_blame=False)
    assert len(list(tiers)) >= 1
    assert tiers.active == 1 and tiers.sources[1].deadline == first.deadline
    assert not tiers.budget_ended


def test_a_scene_whose_planner_times_out_answers_time(monkeypatch, tmp_path):
    from treetamp.planner import solve as solve_scene

    real = subprocess.run

    def timeout(cmd, *args, **kw):
        if Path(cmd[0]).name == "downward":
            raise subprocess.TimeoutExpired(cmd, kw["timeout"])
        return real(cmd, *args, **kw)
    monkeypatch.setattr(subprocess, "run", timeout)
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    r = solve_scene(_scene(tmp_path, inside=False), policy="random", seed=0, time_limit=2.0)
    assert not r.solved and r.stop_reason == "time"


# --- 2. a goal that holds at the start -------------------------------------------------

def test_engine_goal_in_the_initial_facts_is_solved_by_the_empty_plan():
    sol = solve(line_problem(placed=True), seed=0, time_limit=5)
    assert sol.solved and sol.plan == [] and sol.cost == 0.0
    assert sol.stop_reason == "solved"


def _scene(tmp_path: Path, inside: bool) -> Path:
    x = -0.1 if inside else 0.2
    text = f"""name: already-there
family: rearrange
robot: {{base: [-1.0, 0.0, 0.0]}}
tables:
  - {{name: table1, center: [0.0, 0.0], size: [0.8, 0.8, 0.72]}}
boxes:
  - {{name: box0, on: table1, pose: [{x}, 0.0, 0.0], size: [0.05, 0.05, 0.14]}}
regions:
  - {{name: plate, on: table1, center: [-0.1, 0.0], size: [0.2, 0.2]}}
goal: (On box0 plate)
"""
    path = tmp_path / f"scene-{int(inside)}.yaml"
    path.write_text(text)
    return path


def test_a_scene_whose_box_already_stands_in_its_region_is_solved_by_the_empty_plan(tmp_path):
    from treetamp.planner import solve as solve_scene

    r = solve_scene(_scene(tmp_path, inside=True), policy="random", seed=0, time_limit=10)
    assert r.solved and r.validated and r.plan == [] and r.stop_reason == "solved"


def test_the_empty_plan_is_kept_when_the_search_goes_on():
    from treetamp.search.config import SearchConfig

    sol = solve(line_problem(placed=True), seed=0, time_limit=2,
                config=SearchConfig(stop_at_first_plan=False, max_iterations=20))
    assert sol.solved and sol.plan == []


# --- 3. corrupt cache entries ----------------------------------------------------------

def corrupt_once(path: Path, rng: random.Random, plans_only: bool) -> str:
    """One character of a valid entry changed so that it stays valid JSON with its key intact;
    `plans_only`: inside the stored plans (most of an entry is K*'s log, harmless to change)."""
    text = path.read_text()
    key = path.stem
    alphabet = "0123456789abcdefxyz.-+eE,:[]{}\" tn"
    lo, hi = 0, len(text)
    if plans_only:
        lo = text.index('"plans": ') + len('"plans": ')
        hi = text.index('"exhausted"', lo)
    while True:
        i = rng.randrange(lo, hi)
        c = rng.choice(alphabet)
        new = text[:i] + c + text[i + 1:]
        if new == text or key not in new:
            continue
        try:
            json.loads(new)
        except ValueError:
            continue
        path.write_text(new)
        return new


CORRUPTION_CASES = {
    "line": lambda: line_problem(),
    "blocks2d-blocked": lambda: blocks2d.problem("blocked", 0)[0],
}


@pytest.mark.parametrize("name", sorted(CORRUPTION_CASES))
def test_single_character_corruptions_never_change_an_answer(name, cache_home):
    make = CORRUPTION_CASES[name]
    cold = plan_of(solve(make(), seed=0, time_limit=30))
    files = sorted(cache_home.glob("*.json"))
    assert files and cold[0]
    originals = {f: json.loads(f.read_text()) for f in files}
    rng = random.Random(21)
    for trial in range(12):
        f = rng.choice(files)
        bad = corrupt_once(f, rng, plans_only=trial % 3 != 2)
        plancache.clear_memory()                      # as a fresh process would start
        assert plan_of(solve(make(), seed=0, time_limit=30)) == cold, trial
        # The bad entry was rewritten with the answer planned before.
        now = f.read_text()
        assert now != bad, trial
        assert json.loads(now)["entry"]["plans"] == originals[f]["entry"]["plans"], trial


def test_entries_of_the_wrong_shape_are_misses_and_get_rewritten(cache_home):
    prob = line_problem()
    cold = plan_of(solve(prob, seed=0, time_limit=10))
    f = sorted(cache_home.glob("*.json"))[0]
    good = json.loads(f.read_text())
    bad_entries = [
        {"plans": "no", "exhausted": True, "output": ""},
        {"plans": [[1.0]], "exhausted": True, "output": ""},
        {"plans": [["x", [["pick"]]]], "exhausted": True, "output": ""},
        {"plans": [[1.0, [[]]]], "exhausted": True, "output": ""},
        {"plans": [[1.0, [[3]]]], "exhausted": True, "output": ""},
        {"plans": [[-1.0, [["pick"]]]], "exhausted": True, "output": ""},
        {"plans": [[True, [["pick"]]]], "exhausted": True, "output": ""},
        {"plans": [], "exhausted": False, "output": ""},       # exhausted must be len < k
        {"plans": [], "exhausted": True},
        {"plans": [[1.0, ["pick"]]], "exhausted": True, "output": ""},
        {"plans": [[1.0, [["pick", ""]]]], "exhausted": True, "output": ""},
        {"plans": [[1.0, [["pick", ["a"]]]]], "exhausted": True, "output": ""},
        {"plans": [[1.0, [["pick"]], 3]], "exhausted": True, "output": ""},
        {"plans": [[1.0, [["pick"]]]] * 6, "exhausted": False, "output": ""},    # more than k
        {"plans": [], "exhausted": True, "output": 3},
        {**good["entry"], "extra": 1},
    ]
    assert len(sorted(cache_home.glob("*.json"))) == 1
    for bad in bad_entries:
        f.write_text(plancache.encode(f.stem, bad))       # intact, of the wrong shape
        plancache.clear_memory()
        assert plan_of(solve(line_problem(), seed=0, time_limit=10)) == cold, bad
        assert json.loads(f.read_text())["entry"]["plans"] == good["entry"]["plans"], bad
    for envelope in ([], {"format": 1, **{k: good[k] for k in ("key", "sha256", "entry")}},
                     {k: good[k] for k in ("key", "sha256", "entry")}):
        f.write_text(json.dumps(envelope))
        plancache.clear_memory()
        assert plan_of(solve(line_problem(), seed=0, time_limit=10)) == cold


# --- 9. what killed processes leave behind ---------------------------------------------

def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_kstar_folders_are_removed_at_the_next_call(tmp_path, monkeypatch):
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.setattr(kstar, "_swept_at", -float("inf"), raising=False)
    monkeypatch.setenv("TREETAMP_NO_CACHE", "1")
    dead = tmp_path / f"treetamp-kstar-{_dead_pid()}-abc123"
    live = tmp_path / f"treetamp-kstar-{os.getppid()}-def456"       # pytest's parent: alive
    old = tmp_path / "treetamp-kstar-ghi789"                         # no pid, an hour old
    young = tmp_path / "treetamp-kstar-jkl012"                       # no pid, just made
    other = tmp_path / "someone-else-abc"
    for d in (dead, live, old, young, other):
        d.mkdir()
        (d / "output.sas").write_text("x")
    hour_ago = time.time() - 3600
    os.utime(old, (hour_ago, hour_ago))
    os.utime(other, (hour_ago, hour_ago))
    solve(line_problem(), seed=0, time_limit=5)
    assert not dead.exists() and not old.exists()
    assert live.exists() and young.exists() and other.exists()
    # The call's own folder is gone too, and named after its owner.
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(f"treetamp-kstar-{os.getpid()}-")]


def test_stale_temporary_cache_files_are_removed_at_the_next_write(cache_home):
    cache_home.mkdir(parents=True)
    stale = cache_home / ".tmp-abc.json"
    fresh = cache_home / ".tmp-def.json"
    stale.write_text("{")
    fresh.write_text("{")
    old = time.time() - 3600
    os.utime(stale, (old, old))
    plancache.put("0" * 64, {"plans": [], "exhausted": True, "output": ""})
    assert not stale.exists() and fresh.exists()
    assert (cache_home / f"{'0' * 64}.json").exists()


def test_a_disk_entry_round_trips_and_its_checksum_covers_the_payload(cache_home):
    entry = {"plans": [[2.0, [["pick", "a", "p"]]]], "exhausted": True, "output": "log"}
    key = "1" * 64
    plancache.put(key, entry)
    plancache.clear_memory()
    got = plancache.get(key, parse=lambda e: kstar._parse_entry(e, 5))
    assert got.cached and got.plans == (kstar.PlannerPlan(2.0, (("pick", "a", "p"),)),)
    text = (cache_home / f"{key}.json").read_text()
    stored = json.loads(text)
    assert set(stored) == {"format", "key", "sha256", "entry"} and stored["entry"] == entry
    assert stored["sha256"] == plancache.checksum(json.dumps(entry))
    # Every byte counts, even one that reads as the same number.
    plancache.clear_memory()
    assert plancache.get(key) == entry
    (cache_home / f"{key}.json").write_text(text.replace("2.0", "2e0"))
    plancache.clear_memory()
    assert plancache.get(key) is None
