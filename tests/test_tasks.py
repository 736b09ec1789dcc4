"""Tasks as data (tasks/): registry and loading, domain extension, goals as the task's facts,
re-picking, the kitchen task, the symbolic and geometric checks of a plan, the policy's keys."""
from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import treetamp
from treetamp.errors import InputError
from treetamp.lang.pddl import parse_domain
from treetamp.tasks import Task, get_task, registered, symbolic
from treetamp.tasks.replay import ReplayError, plan_segments, symbolic_problems
from treetamp.tasks.robot import base_files, task_files
from treetamp.world.scenario import load_scenario, load_scenario_text, scene_to_yaml

ROOT = Path(__file__).resolve().parent.parent


def test_registry_names_and_paths():
    assert {"pick", "kitchen"} <= set(registered())
    assert get_task(None).name == "pick" and get_task("kitchen").name == "kitchen"
    assert get_task(ROOT / "examples" / "pour").name == "pour"                 # a folder
    assert get_task(str(ROOT / "examples" / "pour" / "task.py")).name == "pour"   # a module
    with pytest.raises(InputError, match="unknown task 'nope'"):
        get_task("nope")


def test_a_broken_task_module_is_bad_input_with_its_line(tmp_path):
    (tmp_path / "task.py").write_text("x = 1\nraise RuntimeError('boom')\n")
    e = pytest.raises(InputError, get_task, tmp_path).value
    assert e.line == 2 and "boom" in e.message
    (tmp_path / "task.py").write_text("x = 1\n")
    assert "must define `task" in pytest.raises(InputError, get_task, tmp_path).value.message


def test_domain_extension_adds_and_replaces_actions_with_positions():
    base, _ = base_files()
    ext = parse_domain("(define (domain k) (:predicates (Clean ?o))\n"
                       " (:action wash :parameters (?o ?p) :precondition (AtPose ?o ?p) :effect (Clean ?o)))",
                       "ext.pddl", base=base)
    assert [a.name for a in ext.actions] == ["move-free-base", "pick", "place", "wash"]
    assert "atpose" in ext.predicates and "clean" in ext.predicates
    e = pytest.raises(InputError, parse_domain,
                      "(define (domain k)\n (:action wash :parameters (?o) :precondition (Nope ?o)))",
                      "ext.pddl", base).value
    assert (e.file, e.line) == ("ext.pddl", 2) and "nope" in e.message.lower()


def test_a_task_action_without_a_replay_is_refused(tmp_path):
    (tmp_path / "d.pddl").write_text("(define (domain k) (:predicates (Clean ?o))\n"
                                     " (:action wash :parameters (?o) :precondition (Holding ?o) :effect (Clean ?o)))")
    with pytest.raises(InputError, match="no replay for action"):
        task_files(Task("k", domain=tmp_path / "d.pddl"))
    domain, _ = task_files(Task("k2", domain=tmp_path / "d.pddl", replay={"wash": symbolic}))
    wash = domain.action("wash")
    assert any(type(e).__name__ == "ForallEffect" for e in wash.effects)   # clears the place-pick guard
    with pytest.raises(ReplayError, match="'wash' has no replay"):
        plan_segments([("wash", ("box1",))], Task("bare"))


KITCHEN = (ROOT / "src/treetamp/data/scenes/kitchen-demo.yaml").read_text()


def test_goals_are_checked_against_the_task(tmp_path):
    path = tmp_path / "k.yaml"
    path.write_text(KITCHEN.replace("(Cleaned box1)", "(Clened box1)"))
    spec = load_scenario(str(path))             # the file itself is well formed
    with pytest.raises(InputError) as err:
        treetamp.solve(spec, time_limit=5)
    e = err.value
    line = KITCHEN.splitlines().index(next(x for x in KITCHEN.splitlines() if x.startswith("goal:"))) + 1
    assert (e.file, e.line) == (str(path), line) and "unknown predicate 'clened'" in e.message
    assert e.column == len("goal: (and (Cleaned box0) (Cooked box0) ") + 1
    path.write_text(KITCHEN.replace("(Cooked box1)", "(Cooked box1 box0)"))
    assert "takes 1 argument" in pytest.raises(InputError, treetamp.solve, str(path)).value.message
    # the pick task knows no Cleaned: --task overrides the scene's own task
    with pytest.raises(InputError, match="unknown predicate 'cleaned'"):
        treetamp.solve(str(ROOT / "src/treetamp/data/scenes/kitchen-demo.yaml"), task="pick")
    out = subprocess.run([sys.executable, "-m", "treetamp", "solve", "kitchen-demo", "--task", "pick"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr and "cleaned" in out.stderr


@pytest.mark.parametrize("policy", ["learned", "random"])
def test_kitchen_cleans_cooks_and_serves_picking_boxes_again(policy):
    r = treetamp.solve("kitchen-demo", policy=policy, seed=0, time_limit=60)
    assert r.task == "kitchen"
    assert r.solved and r.validated, (r.failure, r.problems)
    names = [s["name"] for s in r.plan]
    assert names.count("clean") == 2 and names.count("cook") == 2
    for box in ("box0", "box1"):
        picks = [i for i, s in enumerate(r.plan) if s["name"] == "pick" and s["args"][0] == box]
        assert len(picks) >= 2                                   # picked again after the sink
        clean = next(i for i, s in enumerate(r.plan) if s["name"] == "clean" and s["args"][0] == box)
        cook = next(i for i, s in enumerate(r.plan) if s["name"] == "cook" and s["args"][0] == box)
        assert picks[0] < clean < picks[1] < cook


def test_the_validator_checks_task_facts_symbolically():
    spec = load_scenario("kitchen-demo")
    domain, _ = task_files(get_task("kitchen"))
    from treetamp.lang.pddl import parse_problem
    from treetamp.tasks.kitchen import kitchen_facts
    from treetamp.tasks.robot import problem_text

    pddl = parse_problem(problem_text(spec, domain.name, {}, tuple(kitchen_facts(spec))), domain, "p", None)
    missing = symbolic_problems(domain, pddl, [], spec.goal)
    assert len(missing) == 4 and "(cleaned box0)" in missing[0]     # On is geometric: not here
    # cleaning box0 where it stands (not in a sink) is not applicable: its effect never lands
    after = symbolic_problems(domain, pddl, [("clean", ("box0", "p-box0", "sink1"))], spec.goal)
    assert "(cleaned box0)" not in " ".join(after)                  # effects are applied as given


def test_scene_task_and_region_kind_round_trip():
    spec = load_scenario("kitchen-demo")
    assert spec.task == "kitchen" and {r.kind for r in spec.regions} == {"", "sink", "stove"}
    again = load_scenario_text(scene_to_yaml(spec), "again.yaml")
    assert again == dataclasses.replace(spec, source="again.yaml")


def test_learned_policy_ranks_only_the_streams_it_was_trained_for():
    from treetamp.heuristics.policy import LearnedPolicy
    from treetamp.search.interfaces import Decision
    from treetamp.skeleton.types import StreamStep
    from treetamp.streams.place import PlaceStreams
    from treetamp.world.sim import World

    world = World(load_scenario("open-demo"))
    try:
        pol = LearnedPolicy(world, PlaceStreams(world))
        step = StreamStep("choose-colour", ("box1",), ("#c",))
        dec = Decision("discrete", choices=("red", "green", "blue"))
        rng = np.random.default_rng(0)
        got = [pol.propose(step, dec, {}, (), np.random.default_rng(s)) for s in range(12)]
        assert set(got) == {"red", "green", "blue"}                 # uniform, not "a direction"
        assert pol.fallback(step, dec, {}, ("red",), rng) == "green"
        seed = pol.propose(StreamStep("my-sampler", ("box1",), ("#x",)), Decision("continuous", dim=2),
                           {}, (), rng)
        assert seed.shape == (2,)
    finally:
        world.close()


def test_a_solve_reaches_a_stream_callable_through_at_most_seven_files():
    """cli -> planner -> engine.solve -> the search -> the runner -> the callable: one
    direction, no file twice (tracebacks a user reads stay short)."""
    import traceback

    from treetamp.cli import main
    from treetamp.streams.place import PlaceStreams

    stacks = []
    orig = PlaceStreams.plan_free_motion

    def spy(self, *args, **kwargs):
        if not stacks:
            stacks.append(traceback.extract_stack())
        return orig(self, *args, **kwargs)
    PlaceStreams.plan_free_motion = spy
    try:
        assert main(["solve", "open-demo", "--policy", "random", "--seed", "0"]) == 0
    finally:
        PlaceStreams.plan_free_motion = orig
    files: list[str] = []
    for frame in stacks[0][:-1]:                # up to the callable's caller
        name = frame.filename.replace("\\", "/")
        if "/treetamp/" in name and "/tests/" not in name:
            short = name.split("/treetamp/")[-1]
            if not files or files[-1] != short:
                files.append(short)
    files = files[files.index("cli.py"):]
    assert len(files) == len(set(files)), files                # one direction
    assert len(files) <= 7, files
