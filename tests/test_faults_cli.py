"""Issue 21, items 4 (CLI half), 5 and 8: every command ends cleanly with the right exit status.

0 plan, 1 no plan, 2 bad input (one line, before any planning), 3 an internal error (one
line naming a log file with the traceback), 130 interrupted (at most one line).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from treetamp import cli, cli_args, entry
from treetamp.errors import InputError
from treetamp.world.checks import footprint_fits
from treetamp.world.scenario import load_scenario, load_scenario_text

CLI = [sys.executable, "-m", "treetamp"]
SCRIPT = Path(sys.executable).with_name("treetamp")


def run(*args, **kw):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=60, **kw)


@pytest.fixture
def no_planning(monkeypatch):
    """Any planning fails the test: bad arguments must be refused before it."""
    import treetamp.planner

    def planned(*a, **k):
        raise AssertionError("planning started")

    monkeypatch.setattr(treetamp.planner, "solve", planned)


# ---------------------------------------------------------------- 2: bad arguments, before any work

@pytest.mark.parametrize("argv, words", [
    (["solve", "open-demo", "--seed", "-1"], "--seed"),
    (["solve", "open-demo", "--seed", str(2**32)], "--seed"),
    (["solve", "open-demo", "--time-limit", "nan"], "--time-limit"),
    (["solve", "open-demo", "--time-limit", "inf"], "--time-limit"),
    (["solve", "open-demo", "--time-limit", "0"], "--time-limit"),
    (["solve", "open-demo", "-k", "0"], "-k"),
    (["solve", "open-demo", "-k", "-3"], "-k"),
    (["solve", "open-demo", "--tree", "no/such/dir/t.json"], "no/such/dir"),
    (["solve", "open-demo", "--gif", "no/such/dir/a.gif"], "no/such/dir"),
    (["solve", "open-demo", "--gif", "a.gif", "--gif-fps", "nan"], "--gif-fps"),
    (["skeletons", "--builtin", "pick", "-k", "0"], "-k"),
    (["generate", "open", "--seed", "-1", "--out", "scenes"], "--seed"),
    (["generate", "open", "--out", "no/such/dir/scenes"], "no/such/dir"),
    (["tree", "t.json", "--out", "no/such/dir/t.png"], "no/such/dir"),
    (["tree", "t.json", "--out", "t.png", "--max-nodes", "0"], "--max-nodes"),
    (["features", "open-demo", "--out", "no/such/dir/f.png"], "no/such/dir"),
    (["datagen", "--scenes", "1", "--seed", "-1", "--out", "d"], "--seed"),
    (["datagen", "--scenes", "1", "--seed", "0", "--out", "d", "--label-seed", "-2"], "--label-seed"),
    (["datagen", "--out", "d", "--recheck-zeros", "m", "--recheck-threshold", "nan"], "--recheck-threshold"),
    (["datagen", "--out", "d", "--guide-zeros", "m", "--guide-proposals", "0"], "--guide-proposals"),
    (["datagen", "--out", "d", "--guide-zeros", "m"], "no dataset"),
    (["train", "data", "--out", "no/such/dir/m"], "no/such/dir"),
    (["train", "data", "--out", "m", "--seed", "-1"], "--seed"),
    (["train", "data", "more", "--out", "m"], "data is not a dataset folder"),
    (["eval-model", "--scenes", "open", "--seed", "-4"], "--seed"),
])
def test_bad_arguments_exit_2_with_one_line_before_any_work(argv, words, tmp_path, monkeypatch,
                                                             capsys, no_planning):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err, err
    assert not any(tmp_path.iterdir())          # nothing was written


def test_output_paths_of_the_wrong_kind(tmp_path, capsys, no_planning):
    (tmp_path / "file").write_text("x")
    assert cli.main(["solve", "open-demo", "--tree", str(tmp_path)]) == 2
    assert cli.main(["generate", "open", "--out", str(tmp_path / "file")]) == 2
    assert cli.main(["solve", "open-demo", "--tree", str(tmp_path / "file" / "t.json")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and "folder" in err[0] and "is a file" in err[1] and "not a folder" in err[2]


def test_argument_types_accept_the_edges():
    assert cli_args.seed("0") == 0 and cli_args.seed(str(2**32 - 1)) == 2**32 - 1
    assert cli_args.positive_float("0.5") == 0.5 and cli_args.positive_int("1") == 1
    assert cli_args.fraction("0") == 0.0 and cli_args.fraction("1") == 1.0


def test_tree_file_that_cannot_be_written_after_planning_still_prints_the_plan(tmp_path, monkeypatch, capsys):
    """The folder was checked before planning; if the write still fails (here: the folder is
    gone by then), the answer is printed first and the error is one line."""
    import treetamp.planner

    folder = tmp_path / "out"
    folder.mkdir()
    real = treetamp.planner.solve

    def solve_then_remove_folder(*a, **k):
        r = real(*a, **k)
        folder.rmdir()
        return r

    monkeypatch.setattr(treetamp.planner, "solve", solve_then_remove_folder)
    assert cli.main(["solve", "open-demo", "--policy", "random", "--tree", str(folder / "t.json")]) == 2
    out, err = capsys.readouterr()
    assert "solved in" in out and "(pick box1" in out
    assert len(err.strip().splitlines()) == 1 and "cannot write file" in err and "Traceback" not in err


# ---------------------------------------------------------------- 3: internal errors

def test_internal_error_exits_3_with_one_line_and_the_traceback_in_a_log(tmp_path, monkeypatch, capsys):
    import treetamp.world.generate

    def broken(*a, **k):
        raise RuntimeError("injected fault\nsecond line")

    monkeypatch.setattr(treetamp.world.generate, "generate_scenes", broken)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert cli.main(["generate", "open", "--out", str(tmp_path / "scenes")]) == 3
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "internal error (RuntimeError: injected fault)" in err
    logs = list((tmp_path / "cache" / "treetamp" / "logs").glob("crash-*.log"))
    assert len(logs) == 1 and str(logs[0]) in err
    text = logs[0].read_text()
    assert "Traceback" in text and "RuntimeError: injected fault" in text and "in broken" in text
    assert "command: treetamp generate open --out" in text


def test_crash_log_falls_back_to_the_temp_folder(tmp_path, monkeypatch):
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("x")                       # $XDG_CACHE_HOME is a file: no folder there
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)   # re-read TMPDIR
    try:
        raise ValueError("boom")
    except ValueError as e:
        line = entry.crash_report(e, ["treetamp", "x"])
    logs = list((tmp_path / "treetamp-logs").glob("crash-*.log"))
    assert len(logs) == 1 and str(logs[0]) in line and "ValueError: boom" in line


def test_crash_logs_are_pruned(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(entry, "KEEP_LOGS", 3)
    for i in range(5):
        entry.crash_report(RuntimeError(str(i)), ["treetamp"])
    assert len(list((tmp_path / "treetamp" / "logs").glob("crash-*.log"))) == 3


def test_a_crash_importing_the_cli_is_an_internal_error_too(tmp_path, monkeypatch, capsys):
    def broken(argv=None):
        raise ImportError("half-installed")

    monkeypatch.setattr(cli, "main", broken)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    handler = signal.getsignal(signal.SIGINT)
    try:
        assert entry.main() == 3
    finally:
        signal.signal(signal.SIGINT, handler)       # entry.main leaves Ctrl-C to the default
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "ImportError: half-installed" in err


def test_no_plan_is_still_exit_1():
    r = run("solve", "unreachable-demo", "--policy", "random", "--time-limit", "20")
    assert r.returncode == 1 and "no plan" in r.stdout and r.stderr == "", r.stderr


# ---------------------------------------------------------------- 130: Ctrl-C

def _mapped(pid: int, word: str) -> bool:
    try:
        return word in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.skipif(not SCRIPT.exists() or not Path("/proc/self/maps").exists(),
                    reason="needs the installed console script and /proc")
def test_ctrl_c_during_the_imports_exits_130_with_one_line():
    """The console script, interrupted while the CLI's imports load (numpy is mapped: the
    interpreter's own start-up is over, planning has not begun)."""
    for _ in range(3):
        p = subprocess.Popen([str(SCRIPT), "solve", "open-demo", "--time-limit", "30"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        while not _mapped(p.pid, "numpy") and p.poll() is None and time.monotonic() - t0 < 20:
            time.sleep(0.001)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        assert p.returncode == 130, (p.returncode, err)
        assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err
        assert out == ""


@pytest.mark.skipif(not SCRIPT.exists(), reason="needs the installed console script")
def test_ctrl_c_in_the_first_imports_exits_130_with_one_line():
    """Very early: the signal goes out as soon as `-X importtime` reports argparse, the CLI's
    first import (a fixed 0.05 s sleep may land inside Python's own start-up on a loaded
    machine, before any treetamp code runs)."""
    for _ in range(3):
        p = subprocess.Popen([sys.executable, "-X", "importtime", str(SCRIPT), "solve", "open-demo"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        early = []
        for line in p.stderr:
            early.append(line)
            if line.split("|")[-1].strip() == "argparse":
                break
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        err = [x for x in (*early, *err.splitlines(True)) if not x.startswith("import time:")]
        assert p.returncode == 130, (p.returncode, err)
        assert len(err) <= 1 and not any("Traceback" in x for x in err), err
        assert out == ""


@pytest.mark.parametrize("sig, rc, line", [(signal.SIGINT, 130, "treetamp: interrupted"),
                                           (signal.SIGTERM, 143, "treetamp: terminated")])
def test_ctrl_c_or_sigterm_while_planning_exits_with_one_line(sig, rc, line):
    """A real SIGINT (or `kill PID`, a scheduler's stop) delivered inside the solve, through
    the real entry point."""
    code = textwrap.dedent(f"""
        import os, signal, sys, time
        import treetamp.planner
        from treetamp import entry

        def solve(*a, **k):
            os.kill(os.getpid(), signal.{sig.name})
            time.sleep(10)

        treetamp.planner.solve = solve
        sys.argv = ["treetamp", "solve", "open-demo"]
        sys.exit(entry.main())
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == rc and r.stderr.strip() == line and r.stdout == ""


# ---------------------------------------------------------------- 8: scene checks

SCENE = """\
name: tiny
robot: {{base: [-1.0, 0.0, 0.0]}}
tables:
  - {{name: table1, center: [0.0, 0.0], size: [0.8, 0.8, 0.7]}}
boxes:
  - {{name: box0, on: table1, pose: [0.1, 0.0, 0.0], size: {box}}}
regions:
  - {{name: tray, on: table1, center: [-0.2, 0.2], size: {region}}}
goal: (On box0 tray)
"""


def test_region_too_small_for_its_box_is_bad_input_at_the_region():
    with pytest.raises(InputError) as e:
        load_scenario_text(SCENE.format(box="[0.065, 0.065, 0.15]", region="[0.05, 0.2]"), "s.yaml")
    assert (e.value.file, e.value.line, e.value.column) == ("s.yaml", 8, 57)   # the region's size
    assert "too small for box0" in e.value.message and "(on box0 tray)" in e.value.message


def test_region_that_fits_only_across_its_diagonal_or_just_passes():
    load_scenario_text(SCENE.format(box="[0.30, 0.02, 0.15]", region="[0.25, 0.25]"))     # diagonal
    load_scenario_text(SCENE.format(box="[0.065, 0.065, 0.15]", region="[0.065, 0.065]"))  # exact
    with pytest.raises(InputError, match="too small"):
        load_scenario_text(SCENE.format(box="[0.36, 0.02, 0.15]", region="[0.25, 0.25]"))


def test_footprint_fits_agrees_with_a_dense_sweep_of_yaws():
    import numpy as np

    rng = np.random.default_rng(0)
    t = np.linspace(0.0, np.pi / 2, 20001)
    c, s = np.cos(t), np.sin(t)
    for _ in range(2000):
        p, q = rng.uniform(0.01, 0.5, 2)
        a, b = max(p, q) * rng.uniform(0.6, 1.1), min(p, q) * rng.uniform(1.0, 4.0)
        swept = bool(np.any((p * c + q * s <= a + 1e-12) & (p * s + q * c <= b + 1e-12)))
        assert footprint_fits(p, q, a, b) == swept, (p, q, a, b)


def test_check_and_solve_refuse_the_small_region_with_exit_2(tmp_path):
    f = tmp_path / "tiny.yaml"
    f.write_text(SCENE.format(box="[0.065, 0.065, 0.15]", region="[0.05, 0.2]"))
    for args in (("check", str(f)), ("solve", str(f), "--time-limit", "30")):
        t0 = time.monotonic()
        r = run(*args)
        assert r.returncode == 2 and r.stderr.startswith(f"{f}:8:57: error: region tray"), r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and time.monotonic() - t0 < 15


def test_numbers_with_an_exponent_and_no_dot_are_numbers():
    spec = load_scenario_text(SCENE.format(box="[65e-3, 6.5E-2, 15e-2]", region="[2e-1, 1.0e-1]"))
    assert spec.boxes[0].size == (0.065, 0.065, 0.15) and spec.regions[0].size == (0.2, 0.1)
    with pytest.raises(InputError, match="must be a number, got '1e-9'"):       # quoted: a string
        load_scenario_text(SCENE.format(box="['1e-9', 0.065, 0.15]", region="[0.2, 0.2]"))


def test_builtin_scenes_still_load():
    for name in ("open-demo", "blocked-demo", "cluttered-demo", "unreachable-demo", "pocket-demo"):
        load_scenario(name)
