"""Scene generators: deterministic text, valid scenes, graspable (or never) targets."""
from __future__ import annotations

import numpy as np
import pytest

from treetamp.errors import InputError
from treetamp.streams.pick import DIRECTIONS, PickStreams
from treetamp.world.generate import FAMILIES, generate_scenes, write_scenes
from treetamp.world.scenario import load_scenario, scene_to_yaml
from treetamp.world.sim import World


@pytest.mark.parametrize("family", FAMILIES)
def test_same_seed_same_text_and_valid_files(family, tmp_path):
    a = [scene_to_yaml(s) for s in generate_scenes(family, 4, 7)]
    b = [scene_to_yaml(s) for s in generate_scenes(family, 4, 7)]
    assert a == b
    assert a != [scene_to_yaml(s) for s in generate_scenes(family, 4, 8)]
    paths = write_scenes(generate_scenes(family, 4, 7), tmp_path)
    assert [p.read_text() for p in paths] == a
    for p in paths:
        spec = load_scenario(str(p))           # passes file validation
        assert spec.family == family and spec.target == "box0"


def test_scenes_vary():
    specs = generate_scenes("open", 6, 1)
    assert len({s.tables[0].size for s in specs}) == 6
    assert len({s.robot_base for s in specs}) == 6
    assert len({s.boxes[0].size for s in specs}) == 6


def test_unknown_family():
    with pytest.raises(InputError):
        generate_scenes("messy", 1, 0)


def _directions(spec) -> int:
    w = World(spec)
    try:
        ps = PickStreams(w)
        return sum(ps.direction_feasible(spec.target, d, np.random.default_rng(0), bases=30)[0]
                   for d in DIRECTIONS)
    finally:
        w.close()


@pytest.mark.parametrize("family", ["open", "blocked", "cluttered"])
def test_targets_graspable(family):
    for spec in generate_scenes(family, 3, 0):
        assert _directions(spec) >= 1, spec.name


def test_unreachable_targets_never_graspable():
    for spec in generate_scenes("unreachable", 3, 0):
        assert _directions(spec) == 0, spec.name


def test_every_generated_solvable_target_has_a_free_hand_side():
    """The cheap grasp check (shape + free-floating hand at grasp and pre-grasp) passes for at
    least one side of every target of the solvable families (blocked-0-032 once failed it)."""
    from treetamp.streams.pick import Failed

    for family in ("blocked", "cluttered"):
        for spec in generate_scenes(family, 40, 0):
            with World(spec) as w:
                ps = PickStreams(w)
                free = [d for d in DIRECTIONS
                        if not isinstance(ps.grasp_direction(spec.target, d), Failed)
                        and not isinstance(ps.grasp(spec.target, d), Failed)]
            assert free, spec.name
