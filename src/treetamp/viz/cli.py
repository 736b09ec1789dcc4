"""The viz parts of the `treetamp` command, for treetamp/cli.py to wire in.

    add_tree_parser(sub)            the `tree` subcommand: treetamp tree TREE.json --out FILE.png|svg
    attach_replay_options(parser)   --gif FILE (--gif-size WxH, --gif-fps, --gif-seconds) and
                                    --gui on the `solve` parser
    check_replay_options(args)      before solving: a bad --gif path fails at once (InputError)
    after_solve(args, result, scene_or_spec)
                                    after the solve's times are taken: write the GIF, open the window

Rendering happens only in after_solve, in its own World, after `solve` has returned its
SolveResult (whose time_s is frozen by then): the reported solve time never includes it.
Messages go to stderr when --json is given, so stdout stays one JSON object.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from treetamp import cli_args
from treetamp.errors import InputError


def add_tree_parser(sub: Any) -> argparse.ArgumentParser:
    p = sub.add_parser("tree", help="draw the search tree of a solve (from `solve --tree FILE`)",
                       description="Draw a search tree written by `treetamp solve SCENE --tree FILE`: "
                                   "skeleton branches, decisions with their values, visits, dead "
                                   "branches and their failure reasons, the chosen path.")
    p.add_argument("tree_file", metavar="TREE.json")
    p.add_argument("--out", required=True, metavar="FILE.png|svg", type=cli_args.out_file,
                   help="picture to write (by extension)")
    p.add_argument("--max-nodes", type=cli_args.positive_int, default=120, metavar="N",
                   help="draw at most N nodes; the rest become per-branch summaries (default 120)")
    p.set_defaults(func=cmd_tree)
    return p


def cmd_tree(args: argparse.Namespace) -> int:
    from treetamp.viz.tree_plot import draw_tree, load_tree

    tree = load_tree(args.tree_file)
    info = draw_tree(tree, args.out, max_nodes=args.max_nodes)
    print(f"wrote {args.out}: {info['drawn']} of {info['nodes']} nodes drawn, {info['levels']} levels")
    return 0


def attach_replay_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--gif", metavar="FILE", type=cli_args.out_file,
                        help="replay the validated plan headless into FILE (.gif, or .mp4 with ffmpeg); "
                             "rendered after the solve, not counted in its time")
    parser.add_argument("--gui", action="store_true",
                        help="replay the plan in PyBullet's window (needs a display)")
    parser.add_argument("--gif-size", metavar="WxH", default="320x240", type=_size,
                        help="--gif frame size in pixels (default 320x240)")
    parser.add_argument("--gif-fps", metavar="FPS", type=cli_args.positive_float, default=12.5,
                        help="--gif frames per second while something moves (default 12.5)")
    parser.add_argument("--gif-seconds", metavar="S", type=cli_args.positive_float, default=None,
                        help="--gif length at most (default: 6 s for a pick, 4 s more per "
                             "further grasp or release, at most 30 s)")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"frame size {w}x{h} is out of 16..4096")
    return w, h


def check_replay_options(args: argparse.Namespace) -> None:
    """Fail before solving when the replay could not be written (bad extension, no MP4 encoder)."""
    if getattr(args, "gif", None):
        from treetamp.viz.video import check_path      # imports PIL: only when writing one

        check_path(args.gif)
        fps, secs = getattr(args, "gif_fps", 12.5), getattr(args, "gif_seconds", None)
        if not 1.0 <= fps <= 60.0:
            raise InputError(f"--gif-fps must be in 1..60, got {fps:g}", "<command line>")
        if secs is not None and not 2.0 <= secs <= 600.0:
            raise InputError(f"--gif-seconds must be in 2..600, got {secs:g}", "<command line>")


def after_solve(args: argparse.Namespace, result: Any, scene_or_spec: Any) -> None:
    """Write --gif and open --gui for a finished solve. Never changes the result or its times.

    `scene_or_spec` is what was given to solve(): a built-in name, a scenario path or a SceneSpec."""
    gif, gui = getattr(args, "gif", None), bool(getattr(args, "gui", False))
    if not gif and not gui:
        return
    out = sys.stderr if getattr(args, "json", False) else sys.stdout
    if not result.solved or not result.segments:
        print("replay: no plan, so nothing to replay", file=sys.stderr)
        return
    if not result.validated:
        print("replay: note: this plan did not pass the replay check; showing it anyway", file=sys.stderr)
    spec = _spec(scene_or_spec)
    if gif:
        from treetamp.viz.frames import write_replay

        w, h = getattr(args, "gif_size", (320, 240))
        info = write_replay(spec, result.segments, gif, width=w, height=h,
                            fps=getattr(args, "gif_fps", 12.5),
                            max_seconds=getattr(args, "gif_seconds", None))
        print(f"replay: {info.summary()}", file=out)
    if gui:
        from treetamp.viz.gui import GuiUnavailable, play_gui

        from treetamp.viz.gui import display_problem

        try:
            if display_problem() is None:
                print("replay: playing in the PyBullet window; close it (or Ctrl-C) to finish", file=out)
            play_gui(spec, result.segments)
        except GuiUnavailable as e:
            print(f"replay: {e}", file=sys.stderr)


def _spec(scene_or_spec: Any):
    from treetamp.world.scenario import SceneSpec, load_scenario

    if isinstance(scene_or_spec, SceneSpec):
        return scene_or_spec
    if isinstance(scene_or_spec, (str, Path)):
        return load_scenario(str(scene_or_spec))
    raise TypeError(f"after_solve needs a scene name, path or SceneSpec, got {type(scene_or_spec).__name__}")
