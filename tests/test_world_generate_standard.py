"""The standard problem types (sorting, clutter, distractors, nonmonotonic): deterministic,
valid files, their sizes, their goals, and physics: each target blocked by its movable
blockers (the robot's own hand probe), graspable once they are gone."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from treetamp import cli
from treetamp.engine.kinds import Failed
from treetamp.world.checks import scene_problems
from treetamp.world.generate import FAMILIES, STANDARD_FAMILIES, generate_scenes
from treetamp.world.generate_rearrange import PACK_GAP
from treetamp.world.generate_standard import size_problem, standard_scenes
from treetamp.world.standard_checks import physics_problems, region_layout
from treetamp.world.goals import parse_goal
from treetamp.world.scenario import Obstacle, load_scenario_text, scene_to_yaml

LARGEST = {"sorting": 20, "clutter": 18, "distractors": 50, "nonmonotonic": 4}


def test_families_listed_and_sizes():
    assert set(STANDARD_FAMILIES) <= set(FAMILIES)
    assert STANDARD_FAMILIES == ("sorting", "clutter", "distractors", "nonmonotonic")
    for fam, top in LARGEST.items():
        assert size_problem(fam, top) is None and size_problem(fam, top + 1)
    assert size_problem("clutter", 4) and size_problem("clutter", 15) is None
    with pytest.raises(ValueError):
        standard_scenes("nonmonotonic", 1, 0, 5)


@pytest.mark.parametrize("family", STANDARD_FAMILIES)
def test_deterministic_valid_and_round_trip(family):
    a = generate_scenes(family, 3, 5)
    assert [scene_to_yaml(s) for s in a] == [scene_to_yaml(s) for s in generate_scenes(family, 3, 5)]
    assert [scene_to_yaml(s) for s in a] != [scene_to_yaml(s) for s in generate_scenes(family, 3, 6)]
    for i, spec in enumerate(a):
        assert spec.name == f"{family}-5-{i:03d}" and spec.family == family and spec.target == "box0"
        assert scene_problems(spec, {}) == []
        back = load_scenario_text(scene_to_yaml(spec))
        assert dataclasses.replace(back, source=spec.source) == spec


def _goal_boxes(spec, pred):
    return [f[1] for f in parse_goal(spec.goal) if f[0] == pred]


@pytest.mark.parametrize("family", STANDARD_FAMILIES)
def test_largest_size_and_goal(family):
    n = LARGEST[family]
    spec, = standard_scenes(family, 1, 2, n)
    assert spec.name == f"{family}{n}-2-000" and scene_problems(spec, {}) == []
    facts = parse_goal(spec.goal)
    on = _goal_boxes(spec, "on")
    if family == "sorting":
        assert len(spec.boxes) == 20 and [r.name for r in spec.regions] == ["red", "blue"]
        assert facts == tuple(("on", f"box{i}", ("red", "blue")[i % 2]) for i in range(20))
        assert len({r.on for r in spec.regions} | {"table1"}) == 3
    elif family == "clutter":
        assert len(spec.boxes) == 18 and on == [f"box{3 * i}" for i in range(6)]
    elif family == "distractors":
        assert len(spec.boxes) == 53 and on == ["box0", "box1", "box2"]
        assert {b.on for b in spec.boxes[3:]} == {"table1", "table2"}
    else:
        assert len(spec.boxes) == 8 and on == ["box0", "box2", "box4", "box6"]
        back = [f for f in facts if f[0] == "atpose"]
        assert back == [("atpose", f"box{k}", f"p-box{k}") for k in (1, 3, 5, 7)]
    assert all(spec.box(b).on == "table1" for b in on)
    for region in {f[2] for f in facts if f[0] == "on"}:
        g = next(r for r in spec.regions if r.name == region)
        assert g.on != "table1"
        layout = region_layout(spec, region)
        assert layout is not None and len(layout) == sum(f[0] == "on" and f[2] == region for f in facts)
        w = max(max(spec.box(k).size[:2]) for k, _, _ in layout)
        for i, (_, x, y) in enumerate(layout):
            assert abs(x - g.center[0]) + w / 2 <= g.size[0] / 2 + 1e-9
            assert abs(y - g.center[1]) + w / 2 <= g.size[1] / 2 + 1e-9
            for _, x2, y2 in layout[i + 1:]:
                assert max(abs(x - x2), abs(y - y2)) >= w + PACK_GAP - 1e-9


def _probe(spec, obj):
    """(directions whose hand probe passes, {direction: what the hand hits}, any whole-chain
    direction): the test's own use of the robot's probes."""
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World
    from treetamp.world.types import DIRECTIONS

    with World(spec) as w:
        ps = PickStreams(w)
        open_, hits = [], {}
        for d in DIRECTIONS:
            g = ps.grasp(obj, d)
            if isinstance(g, Failed):
                shape = "wide" in g.detail or "tall" in g.detail
                hits[str(d)] = g.culprits[0] if g.culprits else "shape" if shape else g.detail
            else:
                open_.append(str(d))
        rng = np.random.default_rng(1)
        chain = any(ps.direction_feasible(obj, d, rng, bases=20)[0] for d in DIRECTIONS)
    return open_, hits, chain


def _without(spec, names):
    return dataclasses.replace(spec, boxes=tuple(b for b in spec.boxes if b.name not in names))


@pytest.mark.parametrize("family,blockers", [("clutter", ("box1", "box2")), ("nonmonotonic", ("box1",))])
def test_target_blocked_only_by_its_movable_blockers(family, blockers):
    spec, = standard_scenes(family, 1, 0, 3 if family == "clutter" else 1)
    open_, hits, chain = _probe(spec, "box0")
    assert open_ == [] and not chain, hits
    assert set(hits.values()) <= set(blockers) | {"shape"} and set(hits.values()) & set(blockers), hits
    if family == "nonmonotonic":
        assert hits["+x"] == hits["-x"] == "shape"        # long: only grasps across it
    # some blocker can be grasped now, and with it gone so can the target
    assert any(_probe(spec, k)[2] and _probe(_without(spec, (k,)), "box0")[2] for k in blockers)
    assert physics_problems(spec) == []
    # the checks can fail: a blocker made static, or missing
    static = dataclasses.replace(
        spec, boxes=tuple(b for b in spec.boxes if b.name != blockers[-1]),
        obstacles=(Obstacle("wall0", "table1", spec.box(blockers[-1]).pose, spec.box(blockers[-1]).size),))
    assert any("wall0" in p for p in physics_problems(static))
    assert any("open" in p for p in physics_problems(_without(spec, blockers)))


@pytest.mark.parametrize("family", ["sorting", "distractors"])
def test_every_target_graspable(family):
    spec, = standard_scenes(family, 1, 0, 6 if family == "sorting" else 20)
    for b in _goal_boxes(spec, "on")[:3]:
        assert _probe(spec, b)[2], b
    # and a target nothing could reach is refused
    far = dataclasses.replace(spec.box("box0"), pose=(0.0, 0.0, 0.0))
    t1 = dataclasses.replace(spec.tables[0], size=(3.0, 3.0, spec.tables[0].size[2]))
    wide = dataclasses.replace(spec, tables=(t1,) + spec.tables[1:], boxes=(far,) + spec.boxes[1:])
    assert "box0 cannot be grasped" in physics_problems(wide)


def test_cli_size(tmp_path, capsys):
    assert cli.main(["generate", "clutter", "--size", "4", "--out", str(tmp_path)]) == 2
    assert "multiple of 3" in capsys.readouterr().err
    assert cli.main(["generate", "nonmonotonic", "--size", "2", "--count", "1", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "nonmonotonic2-0-000.yaml").read_text()
    assert text == scene_to_yaml(standard_scenes("nonmonotonic", 1, 0, 2)[0])
    assert len(load_scenario_text(text).boxes) == 4
