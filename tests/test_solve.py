"""End to end: real scenes solved by the tree search over real skeletons, plans replayed."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

import treetamp
from treetamp.planner import solve


@pytest.mark.parametrize("policy", ["random", "learned"])
@pytest.mark.parametrize("scene", ["open-demo", "blocked-demo", "cluttered-demo"])
def test_builtin_scenes_are_solved_and_validated(scene, policy):
    r = treetamp.solve(scene, policy=policy, seed=0, time_limit=60)
    assert r.policy == policy
    assert r.solved and r.validated, (r.failure, r.problems)
    assert [s["name"] for s in r.plan] == ["move-free-base", "pick"]
    assert r.plan[1]["args"][0] == "box1"
    assert r.time_s["total"] >= r.time_s["search"] > 0
    assert r.stats["ik_calls"] >= 1 and r.stats["nodes"] > 2


def test_same_seed_same_plan_and_tree():
    a = solve("blocked-demo", seed=3, keep_tree=True)
    b = solve("blocked-demo", seed=3, keep_tree=True)
    assert a.plan == b.plan
    strip = lambda t: [{k: v for k, v in n.items()} for n in t["nodes"]]  # noqa: E731
    assert strip(a.tree) == strip(b.tree)


def test_unreachable_target_says_every_direction_failed():
    r = solve("unreachable-demo", seed=0, time_limit=60)
    assert not r.solved and r.stop_reason == "exhausted"
    assert r.time_s["total"] < 30
    assert set(r.directions) == {"+z", "+x", "-x", "+y", "-y"}
    for streams in r.directions.values():
        assert sum(n for reasons in streams.values() for n in reasons.values()) > 0
    assert r.failure


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "treetamp.cli", *args], capture_output=True, text=True)


def test_solve_command_json_tree_and_exit_status(tmp_path):
    tree = tmp_path / "tree.json"
    ok = run_cli("solve", "open-demo", "--seed", "1", "--json", "--tree", str(tree))
    assert ok.returncode == 0, ok.stderr
    out = json.loads(ok.stdout)
    assert out["solved"] and out["validated"]
    assert set(out["time_s"]) >= {"total", "load", "skeleton", "search"}
    assert set(out["stats"]) >= {"iterations", "nodes", "skeletons", "ik_calls", "collision_checks"}
    nodes = json.loads(tree.read_text())["nodes"]
    assert {"depth", "kind", "decision", "visits", "value", "alive", "failure"} <= set(nodes[0])
    assert any(n["on_plan"] and n["kind"] == "terminal" for n in nodes)

    no = run_cli("solve", "unreachable-demo", "--json")
    assert no.returncode == 1
    assert set(json.loads(no.stdout)["failure_by_direction"]) == {"+z", "+x", "-x", "+y", "-y"}

    bad = run_cli("solve", "no-such-scene")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "no-such-scene" in bad.stderr
    assert run_cli("solve", "open-demo", "--policy", "psychic").returncode == 2
