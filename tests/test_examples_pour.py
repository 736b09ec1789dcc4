"""The example task outside the package (examples/pour/): solved through the command line and
from Python, every plan replayed and checked (the pour's arm motion with the jug in the hand,
(Poured A B) on the plan's effects)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import treetamp

ROOT = Path(__file__).resolve().parent.parent
SCENE = ROOT / "examples" / "pour" / "scene.yaml"


@pytest.mark.parametrize("policy", ["learned", "random"])
def test_pour_solved_and_validated_over_seeds(policy):
    for seed in range(3):
        r = treetamp.solve(SCENE, policy=policy, seed=seed, time_limit=30)
        assert r.task == "pour" and r.solved and r.validated, (seed, r.failure, r.problems)
        assert [s["name"] for s in r.plan][-1] == "pour"


def test_pour_from_the_command_line_with_task_path():
    out = subprocess.run([sys.executable, "-m", "treetamp", "solve", str(SCENE), "--json",
                          "--task", str(ROOT / "examples" / "pour")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["validated"] and got["task"] == "pour"


def test_the_example_script_runs():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "pour.py"), "--seeds", "2"],
                         capture_output=True, text=True)
    assert out.returncode == 0 and "2/2 solved and validated" in out.stdout, out.stdout + out.stderr
