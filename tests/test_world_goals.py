"""Scene goals and regions (DESIGN §11): the forms, file errors with line numbers, and the
final-state check of (Holding B) / (On B S) in a World."""
from __future__ import annotations

import dataclasses

import pytest

from treetamp.errors import InputError
from treetamp.world.goals import GoalError, final_problems, goal_problems, on_problem, parse_goal
from treetamp.world.scenario import load_scenario_text, scene_to_yaml

SCENE = """\
name: place-001
family: place
robot: {base: [-1.4, 0.0, 0.0]}
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.2, 0.8, 0.7]}
  - {name: table2, center: [0.0, 1.6], size: [0.8, 0.6, 0.6]}
obstacles: []
boxes:
  - {name: box1, on: table1, pose: [-0.4, 0.1, 0.3], size: [0.05, 0.05, 0.12]}
  - {name: box2, on: table1, pose: [0.3, -0.2, 0.0], size: [0.06, 0.06, 0.1]}
regions:
  - {name: tray1, on: table2, center: [0.1, 1.6], size: [0.3, 0.2]}
goal: (and (On box1 tray1) (On box2 table2))
"""


def bad(text: str) -> InputError:
    with pytest.raises(InputError) as err:
        load_scenario_text(text, "scene.yaml")
    return err.value


def test_goal_forms():
    assert parse_goal("(Holding box1)") == (("holding", "box1"),)
    assert parse_goal(" (and (On a tray) (holding b)) ") == (("on", "a", "tray"), ("holding", "b"))
    assert parse_goal("(Cleaned a)") == (("cleaned", "a"),)      # any ground fact of the task's
    for wrong in ("(and)", "(Holding a) x", "(and (On a b)", "box1", "(or (Holding a))", "()",
                  "(On a (b))"):
        with pytest.raises(ValueError):
            parse_goal(wrong)
    e = pytest.raises(GoalError, parse_goal, "(and (On a b) (or x))").value
    assert e.offset == 15


def test_goal_problems_arity_objects_contradictions():
    spec = load_scenario_text(SCENE, "scene.yaml")

    def problems(goal, predicates=None):
        return [m for _, m in goal_problems(dataclasses.replace(spec, goal=goal), predicates)]
    assert problems("(and (On box1 tray1) (AtPose box2 p-box2))") == []
    assert "takes 1 argument" in problems("(Holding)")[0]
    assert "takes 2 argument" in problems("(On box1 tray1 table1)")[0]
    assert problems("(Near box1 tray1)") == []                        # the task decides
    assert "unknown predicate 'near'" in problems("(Near box1 tray1)", {"on": 2, "holding": 1})[0]
    assert "the only pose" in problems("(AtPose box1 p-box2)")[0]
    assert "both in the hand and standing" in problems("(and (Holding box1) (On box1 tray1))")[0]
    assert "cannot stand on both" in problems("(and (On box1 tray1) (On box1 table1))")[0]
    assert problems("(and (On box1 tray1) (On box1 table2))") == []   # the tray is on table2
    assert "holds one box" in problems("(and (Holding box1) (Holding box2))")[0]


def test_regions_load_round_trip_and_name_the_target():
    spec = load_scenario_text(SCENE, "scene.yaml")
    assert spec.regions[0].name == "tray1" and spec.regions[0].size == (0.3, 0.2)
    assert spec.target == "box1"
    again = load_scenario_text(scene_to_yaml(spec), "again.yaml")
    assert again == dataclasses.replace(spec, source="again.yaml")
    # files without regions load as before
    plain = SCENE.replace("regions:\n  - {name: tray1, on: table2, center: [0.1, 1.6], size: [0.3, 0.2]}\n", "")
    assert load_scenario_text(plain.replace("(On box1 tray1)", "(On box1 table2)"), "s.yaml").regions == ()


def test_bad_regions_and_goals_name_the_line():
    e = bad(SCENE.replace("on: table2, center: [0.1, 1.6]", "on: table9, center: [0.1, 1.6]"))
    assert e.line == 12 and "unknown table 'table9'" in e.message
    e = bad(SCENE.replace("center: [0.1, 1.6], size: [0.3, 0.2]", "center: [0.3, 1.6], size: [0.3, 0.2]"))
    assert e.line == 12 and "reaches off table table2" in e.message
    e = bad(SCENE.replace("(On box1 tray1)", "(On box7 tray1)"))
    assert (e.line, e.column) == (13, 12) and "unknown object 'box7'" in e.message
    e = bad(SCENE.replace("(On box1 tray1)", "(On box1 tray9)"))
    assert e.line == 13 and "unknown object 'tray9'" in e.message
    e = bad(SCENE.replace("(On box2 table2)", "(On box2 p-box1)"))
    assert (e.line, e.column) == (13, 28) and "not a table, region or box" in e.message
    e = bad(SCENE.replace("size: [0.3, 0.2]", "size: [0.3]"))
    assert e.line == 12 and "region size" in e.message


def test_on_holds_only_resting_inside_the_surface():
    spec = load_scenario_text(SCENE, "scene.yaml")
    assert on_problem(spec, "box1", 0.1, 1.6, 0.6, 0.3, "tray1") is None
    assert "sticks out of tray1" in on_problem(spec, "box1", 0.24, 1.6, 0.6, 0.0, "tray1")
    assert "floats" in on_problem(spec, "box1", 0.1, 1.6, 0.62, 0.0, "tray1")
    assert "sunk" in on_problem(spec, "box1", 0.1, 1.6, 0.58, 0.0, "tray1")
    assert on_problem(spec, "box2", 0.3, -0.2, 0.7, 0.0, "table1") is None


def test_final_state_in_a_world():
    from treetamp.world.sim import World

    spec = load_scenario_text(SCENE, "scene.yaml")
    here = dataclasses.replace(spec, goal="(and (On box1 table1) (On box2 table1))")
    world = World(here)
    try:
        assert final_problems(here, world) == []
        assert final_problems(spec, world) == [
            "goal (On box1 tray1) does not hold: box1 floats 100 mm above table2",
            "goal (On box2 table2) does not hold: box2 floats 100 mm above table2"]
        held = dataclasses.replace(spec, goal="(Holding box2)")
        assert final_problems(held, world) == ["at the end the hand holds nothing, the goal wants box2"]
        # box2 moved into box1: an interpenetration at the end
        stacked = dataclasses.replace(here, boxes=(here.boxes[0], dataclasses.replace(
            here.boxes[1], pose=(-0.38, 0.1, 0.0))))
        world.reload(stacked)
        assert any("interpenetrate" in p for p in final_problems(stacked, world))
    finally:
        world.close()
