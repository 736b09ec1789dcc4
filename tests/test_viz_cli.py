"""The viz command-line pieces: `tree`, `--gif`/`--gui` on solve, rendering kept out of solve times."""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time

import pytest
from PIL import Image

from treetamp.errors import InputError
from treetamp.planner import solve
from treetamp.viz import cli as vcli
from treetamp.viz import frames as vframes


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="treetamp")
    sub = parser.add_subparsers(dest="command", required=True)
    vcli.add_tree_parser(sub)
    s = sub.add_parser("solve")
    s.add_argument("scene")
    s.add_argument("--json", action="store_true")
    vcli.attach_replay_options(s)
    return parser


@pytest.fixture(scope="module")
def solved():
    r = solve("open-demo", seed=0, time_limit=60, keep_tree=True)
    assert r.solved
    return r


def test_tree_subcommand_writes_the_picture(solved, tmp_path, capsys):
    tree = tmp_path / "tree.json"
    tree.write_text(json.dumps(solved.tree, indent=1))
    out = tmp_path / "tree.png"
    args = _parser().parse_args(["tree", str(tree), "--out", str(out)])
    assert args.func(args) == 0
    assert Image.open(out).format == "PNG"
    assert "nodes drawn" in capsys.readouterr().out
    bad = _parser().parse_args(["tree", str(tree), "--out", str(tmp_path / "t.pdf")])
    with pytest.raises(InputError):
        bad.func(bad)


def test_replay_options_and_early_checks(tmp_path):
    args = _parser().parse_args(["solve", "open-demo", "--gif", str(tmp_path / "a.gif"), "--gui"])
    assert args.gui and args.gif.endswith("a.gif")
    vcli.check_replay_options(args)               # fine
    args.gif = str(tmp_path / "a.webm")
    with pytest.raises(InputError, match=r"\.gif or \.mp4"):
        vcli.check_replay_options(args)


def test_rendering_starts_only_after_solve_and_leaves_its_times_alone(solved, tmp_path, monkeypatch):
    calls = []
    real = vframes.render_replay

    def spy(*a, **k):
        calls.append(time.perf_counter())
        return real(*a, **{**k, "width": 160, "height": 120})

    monkeypatch.setattr(vframes, "render_replay", spy)
    before = dict(solved.time_s)
    args = argparse.Namespace(gif=str(tmp_path / "r.gif"), gui=False, json=True)
    t0 = time.perf_counter()
    vcli.after_solve(args, solved, "open-demo")
    assert len(calls) == 1 and calls[0] >= t0
    assert solved.time_s == before
    assert Image.open(tmp_path / "r.gif").size == (160, 120)


def test_no_plan_and_no_display_give_messages_not_crashes(solved, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    args = argparse.Namespace(gif=None, gui=True, json=False)
    vcli.after_solve(args, solved, "open-demo")
    err = capsys.readouterr().err
    assert "--gui needs a display" in err and "--gif" in err
    failed = solve("unreachable-demo", seed=0, time_limit=30)
    vcli.after_solve(argparse.Namespace(gif=str(tmp_path / "n.gif"), gui=False, json=False),
                     failed, "unreachable-demo")
    assert "nothing to replay" in capsys.readouterr().err
    assert not (tmp_path / "n.gif").exists()


def test_cli_solve_time_excludes_rendering(tmp_path):
    gif = tmp_path / "s.gif"
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "treetamp.cli", "solve", "open-demo", "--json",
                          "--gif", str(gif)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    assert run.returncode == 0, run.stderr
    total = json.loads(run.stdout)["time_s"]["total"]          # stdout is still one JSON object
    render = float(re.search(r"rendered in ([\d.]+) s", run.stderr).group(1))
    assert Image.open(gif).n_frames > 10
    # Disjoint: if the solve's time included the rendering, the two would not fit in the wall time.
    assert total + render <= wall


def test_gif_size_fps_and_length_options(tmp_path, capsys):
    args = _parser().parse_args(["solve", "x", "--gif", str(tmp_path / "a.gif"), "--gif-size", "640x480",
                                 "--gif-fps", "10", "--gif-seconds", "12"])
    assert args.gif_size == (640, 480) and args.gif_fps == 10 and args.gif_seconds == 12
    vcli.check_replay_options(args)
    plain = _parser().parse_args(["solve", "x"])
    assert plain.gif_size == (320, 240) and plain.gif_seconds is None
    for bad in (["--gif-size", "640"], ["--gif-size", "8x8"]):
        with pytest.raises(SystemExit):
            _parser().parse_args(["solve", "x", *bad])
    capsys.readouterr()
    args.gif_fps = 0.0
    with pytest.raises(InputError, match="--gif-fps"):
        vcli.check_replay_options(args)
