"""The label generator on scenes whose answers are known."""
import numpy as np

from treetamp.heuristics.labels import REASONS, label_scene
from treetamp.world.scenario import Box, Obstacle, SceneSpec, Table
from treetamp.world.types import DIRECTIONS

IDX = {str(d): i for i, d in enumerate(DIRECTIONS)}


def _spec(boxes, obstacles=(), table=(1.0, 0.8, 0.7)):
    return SceneSpec("known", "test", (-1.6, 0.0, 0.0), (Table("table1", (0.0, 0.0), table),),
                     tuple(obstacles), tuple(boxes), "(Holding box0)")


def test_edge_box_from_the_top_and_outside():
    # box0 4 cm from the +x edge of the table, free around: +z and +x (facing the floor) work.
    lab = label_scene(_spec([Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12))]))
    d = lab.direction[0]
    assert d[IDX["+z"]] == 1 and d[IDX["+x"]] == 1
    assert lab.reason[0][IDX["+z"]] == REASONS.index("ok")
    # base samples: every row names the target, a direction whose grasp exists, a 0/1 label
    assert len(lab.base_label) > 0 and set(np.unique(lab.base_label)) <= {0, 1}
    assert lab.base_label.sum() >= 2
    assert lab.images.shape == (1, 2, 48, 48)


def test_too_wide_box_fails_on_geometry_only():
    lab = label_scene(_spec([Box("box0", "table1", (0.43, 0.0, 0.0), (0.09, 0.09, 0.12))]))
    assert lab.direction[0].tolist() == [0, 0, 0, 0, 0]
    assert set(lab.reason[0].tolist()) == {REASONS.index("geometry")}
    assert len(lab.base_label) == 0                   # nothing to sample a base for


def test_centre_of_a_big_table_is_unreachable():
    lab = label_scene(_spec([Box("box0", "table1", (0.0, 0.0, 0.0), (0.05, 0.05, 0.12))],
                            table=(2.6, 2.6, 0.7)))
    assert lab.direction[0].tolist() == [0, 0, 0, 0, 0]
    assert lab.base_label.sum() == 0
    assert lab.base_sweep.any()                       # the sweep certified every 0


def test_wall_against_a_side_closes_it():
    # an 8 cm wall 1 cm off the +y face: the hand cannot come from +y; from above (12 cm) it can.
    wall = Obstacle("wall0", "table1", (0.43, 0.045, 0.0), (0.2, 0.02, 0.08))
    lab = label_scene(_spec([Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12))], [wall]))
    d = lab.direction[0]
    assert d[IDX["+y"]] == 0 and lab.reason[0][IDX["+y"]] == REASONS.index("grasp")
    assert d[IDX["+z"]] == 1


def test_labels_are_deterministic():
    spec = _spec([Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12))])
    a, b = label_scene(spec, seed=3), label_scene(spec, seed=3)
    assert np.array_equal(a.direction, b.direction) and np.array_equal(a.base_label, b.base_label)
    assert np.allclose(a.base_seed, b.base_seed)


def test_dense_sweep_is_the_stratified_grid():
    from treetamp.heuristics.labels import DENSE_SWEEP

    cells = {(int(r * 8), int(a * 16), int(y * 3)) for r, a, y in DENSE_SWEEP}
    assert len(DENSE_SWEEP) == len(cells) == 8 * 16 * 3          # every cell of the grid once
    first = {(int(r * 8), int(a * 16)) for r, a, _ in DENSE_SWEEP[:96]}
    assert len(first) > 48                                        # the shuffled order spreads early


def test_dense_sweep_known_answers():
    from treetamp.heuristics.labels import label_rng, dense_feasible
    from treetamp.streams.pick import PickStreams
    from treetamp.world.sim import World

    edge = _spec([Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12))])
    with World(edge) as w:
        ok, why = dense_feasible(w, PickStreams(w), "box0", DIRECTIONS[IDX["+x"]], label_rng("k", "box0", 1, 0))
        assert ok and why == "ok"
    centre = _spec([Box("box0", "table1", (0.0, 0.0, 0.0), (0.05, 0.05, 0.12))], table=(2.6, 2.6, 0.7))
    with World(centre) as w:
        ok, why = dense_feasible(w, PickStreams(w), "box0", DIRECTIONS[IDX["+z"]], label_rng("k", "box0", 0, 0))
        assert not ok and why == "base"


def test_direction_labels_do_not_depend_on_the_label_seed():
    # the label's stability: other random bases and IK restarts give the same answers
    spec = _spec([Box("box0", "table1", (0.43, 0.0, 0.0), (0.05, 0.05, 0.12))])
    a, b = label_scene(spec, seed=0), label_scene(spec, seed=7)
    assert np.array_equal(a.direction, b.direction)
    assert a.direction[0].tolist() == [1, 1, 1, 1, 1]      # a small box at the edge: every side
