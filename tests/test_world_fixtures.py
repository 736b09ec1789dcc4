"""Scenes with known geometry shared by the world and stream tests (no tests in here)."""
from __future__ import annotations

from treetamp.world.scenario import Box, Obstacle, SceneSpec, Table

BOX = Box("box1", "table1", (0.0, 0.0, 0.0), (0.05, 0.05, 0.14))


def open_scene() -> SceneSpec:
    """A box alone at the centre of a small table: every side is free."""
    return SceneSpec("open-test", "open", (-1.5, 0.0, 0.0), (Table("table1", (0.0, 0.0), (0.5, 0.5, 0.7)),),
                     (), (BOX,), "(Holding box1)", "test")


def walled_scene() -> SceneSpec:
    """The same box with low walls 5.5 cm beyond its +x and +y faces."""
    walls = (Obstacle("wall_px", "table1", (0.09, 0.0, 0.0), (0.02, 0.04, 0.1)),
             Obstacle("wall_py", "table1", (0.0, 0.09, 0.0), (0.04, 0.02, 0.1)))
    return SceneSpec("walled-test", "blocked", (-1.5, 0.0, 0.0), (Table("table1", (0.0, 0.0), (0.5, 0.5, 0.7)),),
                     walls, (BOX,), "(Holding box1)", "test")


def centre_scene() -> SceneSpec:
    """The box at the centre of a 2.4 m table."""
    return SceneSpec("centre-test", "unreachable", (-2.0, 0.0, 0.0),
                     (Table("table1", (0.0, 0.0), (2.4, 2.4, 0.7)),), (), (BOX,), "(Holding box1)", "test")
