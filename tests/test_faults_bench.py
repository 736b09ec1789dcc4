"""Issue 21, bench faults: one writer per --out, a killed run is marked killed, --resume reruns a
crashed trial once, and bad numbers are refused before anything runs.

The fake trial functions live at module level so spawned workers import them by name
(`tests.test_faults_bench`), as in test_bench_runner.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from treetamp.bench import results
from treetamp.bench.report import build_report
from treetamp.bench.runner import BenchConfig, Execution, run_bench
from treetamp.bench.trials import Trial, TrialSettings, row_key
from treetamp.cli import main
from treetamp.errors import InputError
from tests.test_bench_runner import fake_trial, make_scenes

ROOT = Path(__file__).resolve().parents[1]


def quiet(**kw) -> Execution:
    return Execution(workers=2, progress=False, **kw)


def held_trial(trial: Trial, settings: TrialSettings) -> dict:
    """'w*' scenes (planned last) wait while the scene folder holds a file `hold`, so the test
    decides when the holder is killed, whatever the machine's load."""
    hold = Path(trial.path).parent / "hold"
    deadline = time.monotonic() + 60
    while trial.scene.startswith("w") and hold.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    return fake_trial(trial, settings)


def flaky_trial(trial: Trial, settings: TrialSettings) -> dict:
    """'flaky*' kills its worker the first time only (a marker file remembers), 'die*' always,
    'raise*' raises (an error, not a crash)."""
    marker = Path(trial.path).with_suffix(".crashed")
    if trial.scene.startswith("flaky") and not marker.exists():
        marker.write_text("once")
        os._exit(9)
    return fake_trial(trial, settings)


HOLDER = """
import sys
from treetamp.bench.runner import BenchConfig, Execution, run_bench
from tests.test_faults_bench import held_trial
cfg = BenchConfig(scenes=[sys.argv[1]], policies=["random", "learned"], repeats=2)
run_bench(sys.argv[2], cfg, Execution(workers=2, progress=False), trial_fn=held_trial)
"""


TERMED = """
import sys
from treetamp import entry
from treetamp.bench.runner import BenchConfig, Execution, run_bench
from tests.test_faults_bench import held_trial
entry.install_handlers()
cfg = BenchConfig(scenes=[sys.argv[1]], policies=["random", "learned"], repeats=2)
try:
    run_bench(sys.argv[2], cfg, Execution(workers=2, progress=False), trial_fn=held_trial)
except KeyboardInterrupt:
    sys.exit(entry.interrupted())
"""


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text() if (task / "children").exists() else ""
        found += [int(x) for x in text.split()]
    return found


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc")
def test_sigterm_stops_the_workers_and_keeps_the_finished_trials(tmp_path):
    """SIGTERM to the bench (not to its workers): its workers stop mid-trial and the rows of
    the finished trials stay."""
    scenes = make_scenes(tmp_path / "scenes", ["a0", "a1", "w0"])
    (scenes / "hold").write_text("")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-c", TERMED, str(scenes), str(out)], cwd=ROOT, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(results.read_rows(out / "trials.csv")) < 8:
            assert p.poll() is None, p.stderr.read()
            time.sleep(0.05)
        assert len(results.read_rows(out / "trials.csv")) == 8     # a0, a1 done; w0 waits
        workers = _children(p.pid)
        assert workers
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 143 and err.strip().splitlines()[-1] == "treetamp: terminated", err
    time.sleep(0.5)
    alive = [w for w in workers if Path(f"/proc/{w}").exists()
             and "Z" not in (Path(f"/proc/{w}/stat").read_text().split()[2:3] or ["Z"])]
    assert not alive                                 # the w0 trials' workers did not go on
    assert len(results.read_rows(out / "trials.csv")) == 8


def test_one_writer_per_folder_and_a_killed_run_is_marked_on_the_next_start(tmp_path, capsys):
    scenes = make_scenes(tmp_path / "s", ["a0", "a1", "w0"])
    hold = scenes / "hold"
    hold.write_text("")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(scenes), str(out)], cwd=ROOT,
                            env=env, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and len(results.read_rows(out / "trials.csv")) < 8:
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.05)
        before = results.read_rows(out / "trials.csv")
        assert len(before) == 8                      # a0, a1 done; w0 waits on `hold`
        # A second writer, resumed or not, API or command line: refused, naming the holder.
        cfg = BenchConfig(scenes=[str(scenes)], policies=["random", "learned"], repeats=2)
        with pytest.raises(InputError, match=f"another bench \\(pid {proc.pid}\\)"):
            run_bench(out, cfg, quiet(resume=True), trial_fn=fake_trial)
        assert main(["bench", "--resume", "--no-progress", "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert f"pid {proc.pid}" in err and "\n" not in err
        assert len(results.read_rows(out / "trials.csv")) == 8
        assert results.read_run(out)["status"] == "running"

        os.kill(proc.pid, signal.SIGKILL)             # no finally runs in the holder
        proc.wait(10)
        # Its workers still wait on `hold`, yet the lock is free: the next start gets it and
        # marks the run killed, even when it is then refused for want of --resume.
        with pytest.raises(InputError, match="--resume"):
            run_bench(out, cfg, quiet(), trial_fn=fake_trial)
        said = capsys.readouterr().out
        assert "killed" in said and f"pid {proc.pid}" in said and "8 finished" in said
        run = results.read_run(out)
        assert run["status"] == "killed"
        assert run["invocations"][0]["status"] == "killed"
        assert run["invocations"][0]["trials_run"] == 8
    finally:
        hold.unlink(missing_ok=True)                 # lets orphaned workers end
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)
        proc.stderr.close()

    summary = run_bench(out, cfg, quiet(resume=True), trial_fn=fake_trial)
    assert summary.ran == 4 and summary.already_done == 8
    after = results.read_rows(out / "trials.csv")
    assert len(after) == 12 and set(Counter(row_key(r) for r in after).values()) == {1}
    assert [dict(r) for r in after[:8]] == [dict(r) for r in before]    # no finished trial lost
    run = results.read_run(out)
    assert run["status"] == "finished"
    assert [i["status"] for i in run["invocations"]] == ["killed", "finished"]
    assert (out / "bench.lock").read_text() == ""     # released: no stale pid left behind


def test_resume_reruns_a_crashed_trial_once(tmp_path, capsys):
    scenes = make_scenes(tmp_path / "s", ["ok1", "flaky1", "die1", "raise1"])
    cfg = BenchConfig(scenes=[str(scenes)], policies=["random"], repeats=1)
    out = tmp_path / "out"
    first = run_bench(out, cfg, quiet(), trial_fn=flaky_trial)
    assert first.ran == 4 and first.bench_failures == 3

    def latest():
        return {r["scene"]: r for r in results.current_rows(results.read_rows(out / "trials.csv"))}

    assert {s: r["stop_reason"] for s, r in latest().items() if r["stop_reason"] in
            ("crash", "error")} == {"flaky1": "crash", "die1": "crash", "raise1": "error"}
    capsys.readouterr()

    second = run_bench(out, cfg, quiet(resume=True), trial_fn=flaky_trial)
    said = capsys.readouterr().out
    assert second.ran == 2 and second.already_done == 2        # the two crashes, not the error
    assert "rerunning 2 trial(s) whose worker crashed" in said
    assert "flaky1" in said and "die1" in said and "raise1" not in said
    rows = latest()
    assert rows["flaky1"]["stop_reason"] in ("solved", "exhausted")   # the rerun's row counts
    assert rows["die1"]["stop_reason"] == "crash"
    assert rows["raise1"]["stop_reason"] == "error"

    third = run_bench(out, cfg, quiet(resume=True), trial_fn=flaky_trial)
    said = capsys.readouterr().out
    assert third.ran == 0 and third.already_done == 4
    assert "1 trial(s) crashed twice and stay crashed" in said and "die1" in said
    assert "rerunning" not in said

    # The crash rows stay in trials.csv (the record), but each trial counts once.
    raw = results.read_rows(out / "trials.csv")
    assert len(raw) == 6 and len(results.current_rows(raw)) == 4
    md = build_report(out, plots_too=False).read_text()
    assert "4 of 4 planned (finished)" in md and "| fake | random | 4 |" in md


BAD = [
    (["--time-limit", "nan"], "--time-limit"), (["--time-limit", "inf"], "--time-limit"),
    (["--time-limit", "-1"], "--time-limit"), (["--time-limit", "0"], "--time-limit"),
    (["--repeats", "0"], "--repeats"), (["--repeats", "-2"], "--repeats"),
    (["--count", "0"], "--count"), (["--count", "-1"], "--count"),
    (["--workers", "0"], "--workers"), (["--workers", "-3"], "--workers"),
    (["-k", "0"], "-k"), (["-k", "-3"], "-k"),
    (["--scene-seed", "-1"], "--scene-seed"),
    (["--trial-timeout", "nan"], "--trial-timeout"), (["--trial-timeout", "0"], "--trial-timeout"),
]


@pytest.mark.parametrize("bad,flag", BAD)
def test_bad_numbers_are_refused_before_anything_runs(tmp_path, capsys, bad, flag):
    out = tmp_path / "o"
    # The defaults that make a wrongly accepted run end quickly (so the test fails, not hangs).
    argv = {"--scenes": "open-demo", "--workers": "1", "--trial-timeout": "5",
            "--time-limit": "1", "--repeats": "1"}
    argv.update({bad[0]: bad[1]})
    args = ["bench", "--no-progress", "--out", str(out)]
    for k, v in argv.items():
        args += [k, v]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and flag in err and bad[1] in err, err
    assert not out.exists()                          # nothing ran, not even a folder


def test_a_stored_bad_budget_is_refused_on_resume(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    # json writes and reads NaN: a run.json from before the check, or edited by hand.
    (out / "run.json").write_text(json.dumps({"config": {"scenes": ["open-demo"],
                                                         "time_limit": float("nan")}}))
    assert main(["bench", "--resume", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--time-limit" in err
    assert not (out / "trials.csv").exists()
