"""The bench runner without the simulator: an injected trial function, local worker processes,
crashes of every kind, resume after a real kill.

The fake trial functions live here, at module level, so spawned workers (and Ray workers)
import them by name: `tests.test_bench_runner`.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from treetamp.bench import results
from treetamp.bench.runner import BenchConfig, Execution, run_bench
from treetamp.bench.trials import DETERMINISTIC, Trial, TrialSettings, row_key
from treetamp.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "src" / "treetamp" / "data" / "scenes" / "open-demo.yaml"


# ----------------------------------------------------------------- fakes (module level: picklable)

def fake_trial(trial: Trial, settings: TrialSettings) -> dict:
    """Deterministic in (scene, policy, seed); misbehaves when the scene name says so."""
    name = trial.scene
    if name.startswith("raise"):
        raise RuntimeError(f"boom in {name}")
    if name.startswith("die"):
        os._exit(7)                              # a hard crash: no exception, no row
    if name.startswith("hang"):
        time.sleep(60)
    if name.startswith("slow"):
        time.sleep(0.25)
    s = trial.seed + (0 if trial.policy == "random" else 1)
    solved = s % 3 != 0
    return {"solved": solved, "validated": solved, "time_total_s": (s % 100) / 10,
            "time_search_s": (s % 50) / 10, "iterations": s % 97, "nodes": s % 89,
            "skeletons": 1 + s % 3, "ik_calls": s % 7,
            "failure": "" if solved else f"inverse-kinematics:ik-unreachable={s % 5 + 1}",
            "stop_reason": "solved" if solved else "exhausted"}


def slow_trial(trial: Trial, settings: TrialSettings) -> dict:
    time.sleep(0.3)
    return fake_trial(trial, settings)


# ----------------------------------------------------------------- helpers

def make_scenes(folder: Path, names: list[str], family: str = "fake") -> Path:
    """Valid scenario files (the built-in demo under other names)."""
    folder.mkdir(parents=True, exist_ok=True)
    text = DEMO.read_text()
    for n in names:
        lines = [f"name: {n}" if ln.startswith("name:") else
                 f"family: {family}" if ln.startswith("family:") else ln for ln in text.splitlines()]
        (folder / f"{n}.yaml").write_text("\n".join(lines) + "\n")
    return folder


def keys(rows) -> Counter:
    return Counter(row_key(r) for r in rows)


def quiet(workers: int = 2, **kw) -> Execution:
    return Execution(workers=workers, progress=False, **kw)


# ----------------------------------------------------------------- tests

def test_every_trial_once_and_both_policies_share_seeds(tmp_path):
    scenes = make_scenes(tmp_path / "s", ["a1", "a2", "a3"])
    cfg = BenchConfig(scenes=[str(scenes)], policies=["random", "learned"], repeats=2)
    summary = run_bench(tmp_path / "out", cfg, quiet(), trial_fn=fake_trial)
    rows = results.read_rows(tmp_path / "out" / "trials.csv")
    assert summary.ran == len(rows) == 12 and set(keys(rows).values()) == {1}
    seeds = {}
    for r in rows:
        seeds.setdefault((r["scene"], r["repeat"]), set()).add(r["seed"])
    assert all(len(s) == 1 for s in seeds.values())          # same seed for both policies
    assert len({next(iter(s)) for s in seeds.values()}) == 6  # different across trials
    assert {r["family"] for r in rows} == {"fake"}
    run = results.read_run(tmp_path / "out")
    assert run["status"] == "finished" and run["trials_planned"] == 12
    assert run["invocations"][0]["machine"]["cpus"] and run["invocations"][0]["versions"]["python"]


def test_crashing_trials_are_recorded_and_the_run_goes_on(tmp_path):
    scenes = make_scenes(tmp_path / "s", ["ok1", "raise1", "die1", "hang1", "ok2"])
    cfg = BenchConfig(scenes=[str(scenes)], policies=["random"], repeats=1)
    summary = run_bench(tmp_path / "out", cfg, quiet(trial_timeout=3.0), trial_fn=fake_trial)
    rows = {r["scene"]: r for r in results.read_rows(tmp_path / "out" / "trials.csv")}
    assert set(rows) == {"ok1", "raise1", "die1", "hang1", "ok2"}
    assert summary.bench_failures == 3
    assert rows["raise1"]["stop_reason"] == "error" and "RuntimeError: boom in raise1" in rows["raise1"]["error"]
    assert rows["die1"]["stop_reason"] == "crash" and "exit code 7" in rows["die1"]["error"]
    assert rows["hang1"]["stop_reason"] == "timeout"
    for bad in ("raise1", "die1", "hang1"):
        assert rows[bad]["solved"] == "False"
    for good in ("ok1", "ok2"):
        assert rows[good]["stop_reason"] in ("solved", "exhausted") and rows[good]["error"] == ""


def test_refuses_an_existing_run_without_resume_and_resume_skips_done(tmp_path):
    scenes = make_scenes(tmp_path / "s", ["b1", "b2"])
    cfg = BenchConfig(scenes=[str(scenes)], policies=["random"], repeats=2)
    run_bench(tmp_path / "out", cfg, quiet(), trial_fn=fake_trial)
    with pytest.raises(InputError, match="--resume"):
        run_bench(tmp_path / "out", cfg, quiet(), trial_fn=fake_trial)
    again = run_bench(tmp_path / "out", cfg, quiet(resume=True), trial_fn=fake_trial)
    assert again.ran == 0 and again.already_done == 4
    # Extending the definition on resume runs only the new trials.
    more = BenchConfig(scenes=[str(scenes)], policies=["random", "other"], repeats=3)
    ext = run_bench(tmp_path / "out", more, quiet(resume=True), trial_fn=fake_trial)
    assert ext.ran == 12 - 4
    rows = results.read_rows(tmp_path / "out" / "trials.csv")
    assert len(rows) == 12 and set(keys(rows).values()) == {1}
    assert len(results.read_run(tmp_path / "out")["invocations"]) == 3
    # ... but not a change of what a trial is.
    other_budget = BenchConfig(scenes=[str(scenes)], policies=["random"], repeats=2, time_limit=5)
    with pytest.raises(InputError, match="mix two budgets"):
        run_bench(tmp_path / "out", other_budget, quiet(resume=True), trial_fn=fake_trial)


KILLED_RUN = """
import sys
from treetamp.bench.runner import BenchConfig, Execution, run_bench
from tests.test_bench_runner import slow_trial
cfg = BenchConfig(scenes=[sys.argv[1]], policies=["random", "learned"], repeats=3)
run_bench(sys.argv[2], cfg, Execution(workers=2, progress=False, resume=len(sys.argv) > 3),
          trial_fn=slow_trial)
"""


def test_resume_after_a_kill_gives_each_trial_exactly_once(tmp_path):
    scenes = make_scenes(tmp_path / "s", [f"k{i}" for i in range(4)])
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", KILLED_RUN, str(scenes), str(out)], cwd=ROOT,
                            env=env, stderr=subprocess.PIPE)
    trials_csv = out / "trials.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(results.read_rows(trials_csv)) < 5:
        assert proc.poll() is None, proc.stderr.read().decode()
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)          # no cleanup, no finally: a real kill
    proc.wait(10)
    proc.stderr.close()
    before = results.read_rows(trials_csv)
    assert 5 <= len(before) < 24
    assert results.read_run(out)["status"] == "running"
    with open(trials_csv, "a") as f:           # as if killed in the middle of writing a row
        f.write("k0,fake,random,2,12345,Tr")
    done = subprocess.run([sys.executable, "-c", KILLED_RUN, str(scenes), str(out), "resume"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    after = results.read_rows(trials_csv)
    assert len(after) == 24 and set(keys(after).values()) == {1}
    # The rows written before the kill are untouched.
    assert [dict(r) for r in after[:len(before)]] == [dict(r) for r in before]
    run = results.read_run(out)
    assert run["status"] == "finished"
    assert [i["trials_to_run"] for i in run["invocations"]] == [24, 24 - len(before)]


def test_deterministic_rows_do_not_depend_on_the_worker_count(tmp_path):
    scenes = make_scenes(tmp_path / "s", ["d1", "d2", "d3"])
    cfg = BenchConfig(scenes=[str(scenes)], policies=["random", "learned"], repeats=2)
    run_bench(tmp_path / "one", cfg, quiet(workers=1), trial_fn=fake_trial)
    run_bench(tmp_path / "two", cfg, quiet(workers=2), trial_fn=fake_trial)

    def table(d):
        return sorted(tuple(r[c] for c in DETERMINISTIC) for r in results.read_rows(d / "trials.csv"))

    assert table(tmp_path / "one") == table(tmp_path / "two")


def test_bad_definitions_are_input_errors(tmp_path):
    scenes = make_scenes(tmp_path / "s", ["e1"])
    with pytest.raises(InputError, match="repeats"):
        run_bench(tmp_path / "o1", BenchConfig(scenes=[str(scenes)], repeats=0), quiet(),
                  trial_fn=fake_trial)
    with pytest.raises(InputError, match="not a family"):
        run_bench(tmp_path / "o2", BenchConfig(scenes=["no-such-thing"]), quiet(), trial_fn=fake_trial)
    with pytest.raises(InputError, match="unknown policy 'greedy'"):
        run_bench(tmp_path / "o3", BenchConfig(scenes=[str(scenes)], policies=["greedy"]), quiet())
    make_scenes(tmp_path / "s2", ["e1"], family="other")
    with pytest.raises(InputError, match="two scenes are named 'e1'"):
        run_bench(tmp_path / "o4", BenchConfig(scenes=[str(scenes), str(tmp_path / "s2")]), quiet(),
                  trial_fn=fake_trial)
