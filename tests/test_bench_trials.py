"""Trial seeds, rows, the results file's crash safety, and the progress line."""
from __future__ import annotations

import io
import subprocess
import sys

from treetamp.bench import results
from treetamp.bench.progress import Progress
from treetamp.bench.trials import (COLUMNS, SceneRef, Trial, TrialSettings, format_failure,
                                   parse_failure, plan_trials, run_trial, trial_seed)


def test_seed_is_a_stable_function_of_scene_and_repeat():
    assert trial_seed("open-0-003", 2) == trial_seed("open-0-003", 2)
    assert len({trial_seed("open-0-003", r) for r in range(5)}) == 5
    assert trial_seed("open-0-003", 0) != trial_seed("open-0-004", 0)
    # Not Python's hash(): the same in a fresh interpreter (hash randomisation on).
    out = subprocess.run([sys.executable, "-c", "from treetamp.bench.trials import trial_seed;"
                          "print(trial_seed('open-0-003', 2))"], capture_output=True, text=True,
                         env={"PYTHONHASHSEED": "random"}, check=True)
    assert int(out.stdout) == trial_seed("open-0-003", 2)
    assert 0 <= trial_seed("x", 0) < 2**32


def test_plan_puts_both_policies_of_a_trial_side_by_side():
    scenes = [SceneRef("s1", "f", "s1.yaml"), SceneRef("s2", "f", "s2.yaml")]
    plan = plan_trials(scenes, ["random", "learned"], 2)
    assert [(t.scene, t.repeat, t.policy) for t in plan[:4]] == [
        ("s1", 0, "random"), ("s1", 0, "learned"), ("s1", 1, "random"), ("s1", 1, "learned")]
    assert plan[0].seed == plan[1].seed != plan[2].seed
    assert len({t.key for t in plan}) == 8


def test_failure_cell_round_trips():
    f = {"sample-base-position": {"base-collision": 3}, "inverse-kinematics": {"ik-unreachable": 2,
                                                                                "collision": 1}}
    cell = format_failure(f)
    assert cell == ("inverse-kinematics:collision=1; inverse-kinematics:ik-unreachable=2; "
                    "sample-base-position:base-collision=3")
    assert parse_failure(cell) == f and parse_failure("") == {}


def _raises(trial, settings):
    raise ValueError("bad\nthing")


def test_an_exception_becomes_a_complete_failed_row():
    t = Trial("s1", "f", "s1.yaml", "random", 0, 42)
    row = run_trial(_raises, t, TrialSettings())
    assert set(row) == set(COLUMNS)
    assert row["stop_reason"] == "error" and row["solved"] is False
    assert row["error"].startswith("ValueError: bad") and "test_bench_trials.py" in row["error"]
    assert (row["scene"], row["policy"], row["repeat"], row["seed"]) == ("s1", "random", 0, 42)


def test_trials_file_appends_one_line_per_row_and_repairs_a_torn_tail(tmp_path):
    path = tmp_path / "trials.csv"
    with results.TrialsFile(path) as w:
        w.append({"scene": "a", "policy": "random", "repeat": 0, "error": "two\nlines"})
        w.append({"scene": "b", "policy": "random", "repeat": 0})
    assert len(path.read_text().splitlines()) == 3          # header + one line per row
    with open(path, "a") as f:
        f.write("c,fam,random,0,1,Tru")                     # killed mid-write
    assert [r["scene"] for r in results.read_rows(path)] == ["a", "b"]
    with results.TrialsFile(path) as w:                      # reopening cuts the torn line
        assert w.done_keys() == {("a", "random", 0), ("b", "random", 0)}
        w.append({"scene": "c", "policy": "random", "repeat": 0})
    rows = results.read_rows(path)
    assert [r["scene"] for r in rows] == ["a", "b", "c"] and rows[0]["error"] == "two | lines"


def test_progress_prints_plain_lines_when_not_a_tty():
    buf = io.StringIO()
    p = Progress(40, done_before=0, stream=buf, tty=False)
    for i in range(40):
        p.update({"solved": "True" if i % 2 else "False", "stop_reason": "solved"})
    p.update  # noqa: B018
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue()
    assert lines[0].startswith("[") and "0/40" in lines[0]
    assert "40/40" in lines[-1] and "solved 50%" in lines[-1] and "done" in lines[-1]
    assert 10 <= len(lines) <= 25                            # every 5 %, not every trial
    assert "ETA" in lines[1]


def test_progress_redraws_in_place_on_a_tty_and_shows_each_error_once():
    buf = io.StringIO()
    p = Progress(3, done_before=1, solved_before=1, stream=buf, tty=True)
    for _ in range(2):
        p.update({"solved": False, "stop_reason": "error", "error": "InputError: no models",
                  "policy": "learned", "scene": "s", "repeat": 0})
    p.close()
    text = buf.getvalue()
    assert text.count("no models") == 1 and "\r\x1b[2K" in text and "3/3" in text
    assert "solved 33%" in text and "errors 2" in text
