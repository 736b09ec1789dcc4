"""Issue 19, item 8: the reviewer's clean-ups hold (one failure type, one home for each shared
rule, no dead code, no private names across modules, README pictures made by their commands)."""
from __future__ import annotations

import ast
import functools
import re
import shlex
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "treetamp"


@functools.lru_cache(maxsize=1)
def _parsed() -> tuple[tuple[Path, str, ast.Module], ...]:
    files = sorted(p for p in SRC.rglob("*.py") if "__pycache__" not in p.parts)
    return tuple((p, p.read_text(), ast.parse(p.read_text())) for p in files)


# ---------------------------------------------------------------- 1, 2: one failure type
def test_streams_return_the_engines_failed_and_the_map_binds_them_as_they_are():
    import treetamp.streams.pick as pick
    import treetamp.streams.pick_map as pick_map
    import treetamp.world.types as types
    from treetamp.engine.kinds import Failed
    from treetamp.streams.place import PlaceStreams
    from treetamp.world.scenario import load_scenario
    from treetamp.world.sim import World
    from treetamp.world.types import Direction

    assert not hasattr(types, "StreamFailure") and not hasattr(pick, "body_of")
    assert not hasattr(pick_map, "_out")
    with World(load_scenario("pocket-demo")) as w:
        s = PlaceStreams(w)
        m = pick_map.pick_stream_map(s)
        # The hand probe's failure names box1 (in front of the pocket's open side) and its
        # initial pose object, straight from the collision test: no text parsed back.
        got = m["sample-grasp"].fn("box0", Direction.NX)
        assert isinstance(got, Failed) and got.culprits == ("box1", "p-box1")
        tcp = s.grasp_matrix("box0", pick.G.make_grasp("box0", Direction.NX, w.sizes["box0"]))
        assert w.collision.gripper_check(tcp, ignore=("box0",)) == "box1"
        # A base inside table1 fails as the engine's Failed too, and blames nothing.
        g = s.grasp("box1", Direction.PZ)
        inside = [q for q in (m["sample-base-position"].fn("box1", None, Direction.PZ, g, np.array([0.0, u, 0.5]))
                              for u in np.linspace(0, 1, 9)) if isinstance(q, Failed)]
        assert inside and all(f.reason == "base-collision" and f.culprits == () for f in inside)


def test_a_crash_inside_a_stream_is_its_failed_error():
    from treetamp.engine.kinds import Failed
    from treetamp.streams.pick import PickStreams
    from treetamp.world.scenario import load_scenario
    from treetamp.world.sim import World

    with World(load_scenario("open-demo")) as w:
        got = PickStreams(w).grasp("no-such-box", "+z")
    assert isinstance(got, Failed) and got.reason == "error" and "KeyError" in got.detail


# ---------------------------------------------------------------- 3: p-BOX made in one place
def test_the_initial_pose_name_is_built_only_by_goals_initial_pose_name():
    built = [f"{p.relative_to(ROOT)}:{i}" for p, text, _ in _parsed()
             for i, line in enumerate(text.splitlines(), 1)
             if re.search(r"""f["']p-\{|["']p-["']\s*\+""", line)]
    assert len(built) == 1 and built[0].startswith("src/treetamp/world/goals.py:"), built


# ---------------------------------------------------------------- 4: one home each
@functools.lru_cache(maxsize=1)
def _definitions() -> dict[str, list[str]]:
    """Module-level and class-level names -> the files that assign or define them."""
    out: dict[str, list[str]] = {}
    for p, _, tree in _parsed():
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign):
                names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names = [node.name]
            else:
                continue
            for n in names:
                out.setdefault(n, []).append(p.name)
    return out


def _defined(name: str) -> list[str]:
    return _definitions().get(name, [])


def test_ring_constants_resolutions_and_base_diff_have_one_home():
    assert _defined("REACH") == ["ring.py"] and _defined("YAW_SPREAD") == ["ring.py"]
    assert _defined("BASE_RES") == ["motion.py"] and _defined("ARM_RES") == ["motion.py"]
    assert _defined("base_diff") == ["motion.py"] and _defined("_base_diff") == []
    from treetamp.streams import pick, place
    from treetamp.world import motion, validate

    assert pick.BASE_RES is validate.BASE_RES is motion.BASE_RES
    assert pick.ARM_RES is place.ARM_RES is validate.ARM_RES is motion.ARM_RES
    # The arm mount offset turns into shoulder positions in ring.py only.
    users = [p.name for p, text, _ in _parsed() if "MOUNT_XY" in text]
    assert sorted(users) == ["ring.py", "robot.py"], users


def test_the_seed_to_base_mapping_is_the_same_for_one_seed_and_many():
    from treetamp.streams import ring as RG

    rg = RG.ring(0.2, (0.0, -1.0))
    seeds = np.random.default_rng(0).random((50, 3))
    many = RG.base_from_seed(0.3, -0.4, rg, seeds[:, 0], seeds[:, 1], seeds[:, 2], np)
    for k, s in enumerate(seeds):
        one = RG.base_from_seed(0.3, -0.4, rg, s[0], s[1], s[2])
        assert np.allclose([one[0], one[1], one[2]], [many[0][k], many[1][k], many[2][k]], atol=1e-12)
    assert RG.ring(0.9, None) is None and RG.ring(0.0, None)[2:] == (0.0, np.pi)


def test_the_rectangle_test_keeps_each_callers_touching_rule():
    from treetamp.heuristics.reach import overlaps
    from treetamp.world import planar as P
    from treetamp.world.geometry import rects_overlap

    # Two squares of half side 0.25 whose edges touch (centres 0.5 apart).
    assert bool(rects_overlap(0.5, 0.0, 0.0, 0.25, 0.25, 0.0, 0.25, 0.25, touching=True))
    assert not bool(rects_overlap(0.5, 0.0, 0.0, 0.25, 0.25, 0.0, 0.25, 0.25, touching=False))
    assert not bool(rects_overlap(0.5 + 1e-9, 0.0, 0.0, 0.25, 0.25, 0.0, 0.25, 0.25, touching=True))
    # The heuristics count a touching footprint as blocked, the planar paths as free.
    base = np.array([[0.0, 0.0, 0.0]])
    assert overlaps(base, np.array([[0.5, 0.0, 0.25, 0.25, 0.0]]), half=0.25)[0]
    rect = P.Rect("t", 0.5, 0.0, 0.0, 0.25, 0.25)
    assert P.footprint_hits(base, (rect,), P.Footprint(0.0, 0.0, 0.25, 0.25))[0] == -1
    assert P.footprint_hits(base, (rect,), P.Footprint(0.0, 0.0, 0.26, 0.25))[0] == 0
    # Nothing else writes the separating-axis projections.
    sat = [p.name for p, text, _ in _parsed() if re.search(r"np\.abs\(np\.cos\([a-z_]+ - a\)\)", text)]
    assert sat == ["geometry.py"], sat


# ---------------------------------------------------------------- 5: tests that can fail
def test_no_test_is_skipped_on_a_module_of_its_own_project_or_asserts_a_tautology():
    bad = []
    for p in sorted((ROOT / "tests").glob("test_*.py")):
        if p.name == Path(__file__).name:
            continue
        text = p.read_text()
        if re.search(r"importorskip\(\s*[\"']treetamp", text) or "_cli_wired" in text:
            bad.append(p.name)
        if re.search(r"isinstance\(.*, object\)\s*$", text, re.M):
            bad.append(p.name)
    assert bad == [], bad


# ---------------------------------------------------------------- 6: dead code
def test_dead_code_is_gone():
    import treetamp.search.interfaces as interfaces
    import treetamp.viz.frames as frames
    import treetamp.world.scenario as scenario

    assert not hasattr(scenario, "check_spec") and not hasattr(interfaces, "DynamicChoices")
    assert not hasattr(frames, "write_strip")


# ---------------------------------------------------------------- 7: private names stay private
def test_no_private_name_is_imported_across_modules():
    found = []
    for p, _, tree in _parsed():
        modules = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("treetamp"):
                found += [f"{p.name}: {node.module}.{a.name}" for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
                modules.update({a.asname or a.name: node.module for a in node.names})
            elif isinstance(node, ast.Import):
                modules.update({a.asname or a.name: a.name for a in node.names if a.name.startswith("treetamp")})
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                found.append(f"{p.name}: {node.value.id}.{node.attr}")
    assert found == [], found


# ---------------------------------------------------------------- 8: README pictures
def test_the_readme_solve_behind_the_blocked_demo_tree_makes_the_pictures_search(tmp_path, capsys):
    """docs/img/tree.png is titled "solved, 18 iterations, 33 nodes" (a random-policy search):
    the README's command for it must make that tree, not the learned policy's one path."""
    import json

    from treetamp.cli import main

    text = (ROOT / "README.md").read_text()
    line = next(x for x in text.splitlines() if x.startswith("treetamp solve blocked-demo") and "docs/img/solve.gif" in x)
    args = shlex.split(line)[1:]
    tree = tmp_path / "tree.json"
    args[args.index("--tree") + 1] = str(tree)
    gif = args.index("--gif")
    del args[gif:gif + 2]                          # the replay is not what is tested (seconds)
    assert main(args) == 0
    summary = json.loads(tree.read_text())["summary"]
    assert (summary["iterations"], summary["nodes"], summary["policy"]) == (18, 33, "random"), summary
    assert "docs/img/tree.png" in text and f"--tree {shlex.split(line)[shlex.split(line).index('--tree') + 1]}" in text
