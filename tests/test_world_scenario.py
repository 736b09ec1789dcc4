"""Scenario files: the DESIGN §8 format, built-ins, and clear errors with line numbers."""
from __future__ import annotations

import pytest

from treetamp.errors import InputError
from treetamp.world.scenario import builtin_names, load_scenario, load_scenario_text, scene_to_yaml

GOOD = """\
name: blocked-017
family: blocked            # free text, used to group results
robot: {base: [-1.2, 0.0, 0.0]}            # x, y, yaw
tables:
  - {name: table1, center: [0.0, 0.0], size: [1.2, 0.8, 0.70]}   # sx, sy, height
obstacles:                                  # static, never grasped
  - {name: block1, on: table1, pose: [0.1, 0.0, 0.0], size: [0.3, 0.3, 0.3]}
boxes:                                      # movable
  - {name: box1, on: table1, pose: [0.35, 0.2, 0.4], size: [0.05, 0.05, 0.12]}
  - {name: box2, on: table1, pose: [0.45, -0.2, 0.0], size: [0.06, 0.06, 0.10]}
goal: (Holding box1)
"""


def bad(text: str) -> InputError:
    with pytest.raises(InputError) as err:
        load_scenario_text(text, "scene.yaml")
    return err.value


def test_design_example_loads():
    s = load_scenario_text(GOOD, "scene.yaml")
    assert s.name == "blocked-017" and s.family == "blocked"
    assert s.robot_base == (-1.2, 0.0, 0.0)
    assert [b.name for b in s.boxes] == ["box1", "box2"]
    assert s.obstacles[0].on == "table1" and s.target == "box1"
    assert s.support_top("block1") == pytest.approx(1.0)


def test_round_trip_is_identical():
    s = load_scenario_text(GOOD, "a.yaml")
    text = scene_to_yaml(s)
    s2 = load_scenario_text(text, "a.yaml")
    assert s2 == s and scene_to_yaml(s2) == text


def test_builtins():
    names = builtin_names()
    for n in ("open-demo", "blocked-demo", "unreachable-demo", "cluttered-demo"):
        assert n in names
        assert load_scenario(n).name == n


def test_unknown_file_or_builtin():
    err = bad_file("no-such-scene")
    assert "built-in" in err.message


def bad_file(arg: str) -> InputError:
    with pytest.raises(InputError) as err:
        load_scenario(arg)
    return err.value


def test_unknown_support_names_line():
    err = bad(GOOD.replace("{name: box2, on: table1", "{name: box2, on: tabel1"))
    assert "unknown support 'tabel1'" in err.message and err.line == 10 and err.column > 1
    assert err.file == "scene.yaml"
    assert str(err).startswith("scene.yaml:10:")


def test_box_floating_and_sunk():
    err = bad(GOOD.replace("pose: [0.45, -0.2, 0.0]", "pose: [0.45, -0.2, 0.8, 0.0]"))
    assert "floats" in err.message and err.line == 10
    err = bad(GOOD.replace("pose: [0.45, -0.2, 0.0]", "pose: [0.45, -0.2, 0.6, 0.0]"))
    assert "sunk" in err.message
    # An explicit height that matches the table is fine.
    load_scenario_text(GOOD.replace("pose: [0.45, -0.2, 0.0]", "pose: [0.45, -0.2, 0.7, 0.0]"))


def test_box_on_floor_inside_a_table_is_sunk_into_it():
    err = bad(GOOD.replace("{name: box2, on: table1", "{name: box2, on: floor"))
    assert "interpenetrate" in err.message and "table1" in err.message


def test_boxes_interpenetrating():
    err = bad(GOOD.replace("pose: [0.45, -0.2, 0.0]", "pose: [0.37, 0.21, 0.0]"))
    assert "box1 and box box2 interpenetrate" in err.message and err.line == 10


def test_box_off_its_table():
    err = bad(GOOD.replace("pose: [0.45, -0.2, 0.0]", "pose: [0.59, -0.2, 0.0]"))
    assert "off its support table1" in err.message and err.line == 10


def test_robot_start_inside_furniture():
    err = bad(GOOD.replace("base: [-1.2, 0.0, 0.0]", "base: [-0.7, 0.0, 0.0]"))
    assert "robot start is inside table1" in err.message and err.line == 3


@pytest.mark.parametrize("old,new,words", [
    ("goal: (Holding box1)\n", "", "missing field 'goal'"),
    ("size: [1.2, 0.8, 0.70]", "size: [1.2, 0.8]", "list of 3 numbers"),
    ("obstacles:                                  # static, never grasped\n  - {name: block1, on: table1, pose: [0.1, 0.0, 0.0], size: [0.3, 0.3, 0.3]}\n",
     "obstacles: 3\n", "must be a list"),
    ("center: [0.0, 0.0]", "center: [0.0, zero]", "must be a number"),
    ("center: [0.0, 0.0]", "center: [0.0, true]", "must be a number"),
    ("name: blocked-017", "name: [a]", "must be a string"),
    ("family: blocked", "famly: blocked", "unknown field 'famly'"),
    ("size: [0.05, 0.05, 0.12]", "size: [0.05, -0.05, 0.12]", "must be positive"),
    ("goal: (Holding box1)", "goal: (Holding box9)", "unknown object 'box9'"),
    ("name: box2", "name: box1", "duplicate name 'box1'"),
    ("robot: {base: [-1.2, 0.0, 0.0]}", "robot: {bse: [-1.2, 0.0, 0.0]}", "unknown field 'bse'"),
    ("{name: box2, on: table1", "{name: box2, on: box1", "off its support box1"),
])
def test_bad_fields(old, new, words):
    text = GOOD.replace(old, new)
    assert text != GOOD
    err = bad(text)
    assert words in err.message
    assert err.line >= 1


def test_not_yaml_names_position():
    err = bad("name: [unclosed\n")
    assert "not valid YAML" in err.message and err.line >= 1


def test_shelf_on_an_obstacle():
    text = GOOD.replace(
        "boxes:", "  - {name: slab, on: block1, pose: [0.1, 0.0, 0.0], size: [0.5, 0.2, 0.02]}\nboxes:")
    s = load_scenario_text(text)
    assert s.support_top("slab") == pytest.approx(1.02)
