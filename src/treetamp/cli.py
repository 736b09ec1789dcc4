"""The `treetamp` command. Exit status: 0 success, 1 no plan within the budget (with reasons),
2 bad input (one line, found before any planning), 3 an internal error (one line naming a log
file that holds the traceback), 130 interrupted, 143 terminated (SIGTERM)."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Sequence

from treetamp import cli_args
from treetamp.errors import InputError

DATA = Path(__file__).parent / "data"
BUILTIN_TASKS = {"pick": (DATA / "pick_domain.pddl", DATA / "pick_stream.pddl", DATA / "pick_problem.pddl")}


def _read(path: str) -> str:
    try:
        return Path(path).read_text()
    except OSError as e:
        raise InputError(f"cannot read file: {e.strerror}", path) from None


def _pddl_kind(text: str) -> str:
    import re

    m = re.search(r"\(\s*define\s*\(\s*(domain|problem|stream)\b", text, re.IGNORECASE)
    return m.group(1).lower() if m else "unknown"


def cmd_check(args) -> int:
    from treetamp.lang.pddl import parse_domain, parse_problem
    from treetamp.lang.streams import parse_streams

    texts = {f: _read(f) for f in args.files}
    domain = None
    kinds = {}
    for f, text in texts.items():
        kinds[f] = "scenario" if f.endswith((".yaml", ".yml")) else _pddl_kind(text)
        if kinds[f] == "domain":
            domain = parse_domain(text, f)
            for w in domain.warnings:
                print(w, file=sys.stderr)
    streams = {f: parse_streams(t, f, domain) for f, t in texts.items() if kinds[f] == "stream"}
    for sf in streams.values():
        for w in sf.warnings:
            print(w, file=sys.stderr)
    for f, text in texts.items():
        kind = kinds[f]
        if kind == "problem":
            if domain is None:
                raise InputError("a problem file is checked against its domain: pass the domain "
                                 "file too, e.g. `treetamp check domain.pddl problem.pddl`", f)
            parse_problem(text, domain, f, next(iter(streams.values()), None))
        elif kind == "scenario":
            from treetamp.world.scenario import load_scenario

            load_scenario(f)
        elif kind == "unknown":
            raise InputError("expected a PDDL file starting with '(define (domain|problem|stream ...)' "
                             "or a scenario file ending in .yaml", f, 1, 1)
        print(f"{f}: ok ({kind})")
    return 0


def _task_files(args) -> tuple[str, str, str]:
    if args.builtin:
        if args.builtin not in BUILTIN_TASKS:
            raise InputError(f"unknown built-in task {args.builtin!r}; expected one of "
                             f"{', '.join(BUILTIN_TASKS)}", "<command line>")
        return tuple(map(str, BUILTIN_TASKS[args.builtin]))  # type: ignore[return-value]
    if len(args.files) != 3:
        raise InputError("expected DOMAIN STREAM PROBLEM (three files) or --builtin NAME", "<command line>")
    return tuple(args.files)  # type: ignore[return-value]


def cmd_skeletons(args) -> int:
    from treetamp.lang.pddl import parse_domain, parse_problem
    from treetamp.lang.streams import parse_streams
    from treetamp.skeleton.generate import generate_skeletons

    dfile, sfile, pfile = _task_files(args)
    domain = parse_domain(_read(dfile), dfile)
    streams = parse_streams(_read(sfile), sfile, domain)
    problem = parse_problem(_read(pfile), domain, pfile, streams)
    report = generate_skeletons(domain, streams, problem, k=args.k)
    if args.json:
        print(json.dumps([skeleton_json(s) for s in report.skeletons], indent=2))
    else:
        for i, s in enumerate(report.skeletons):
            print(f"skeleton {i}  cost {s.cost:g}")
            for a in s.actions:
                print(f"  {a}")
            print("  operators: " + " -> ".join(str(o) for o in s.operators))
        print(f"{len(report.skeletons)} skeleton(s) from {report.plans_seen} plan(s) in "
              f"{report.planner_calls} planner call(s), {report.time_s:.2f} s; rejected: "
              f"{dict(report.rejected) or 'none'}{'; plan space exhausted' if report.exhausted else ''}")
    return 0 if report.skeletons else 1


def skeleton_json(s) -> dict:
    from treetamp.skeleton.types import StreamStep

    ops = []
    for o in s.operators:
        if isinstance(o, StreamStep):
            ops.append({"stream": o.stream, "inputs": list(o.inputs), "outputs": list(o.outputs),
                        **({"negated": True} if o.negated else {})})
        else:
            ops.append({"action": o.action, "args": list(o.args)})
    return {"cost": s.cost, "actions": [{"name": a.action, "args": list(a.args)} for a in s.actions],
            "operators": ops}


def cmd_solve(args) -> int:
    from treetamp.planner import solve

    from treetamp.viz.cli import after_solve, check_replay_options

    check_replay_options(args)      # a bad --gif is bad input: say so before planning
    result = solve(args.scene, policy=args.policy, seed=args.seed, time_limit=args.time_limit,
                   k=args.k, keep_tree=bool(args.tree), task=args.task)
    if args.json:
        print(json.dumps(result.to_json(), indent=2))
    else:
        t = result.time_s
        if result.solved:
            print(f"{result.scene}: solved in {t['total']:.2f} s (load {t['load']:.2f}, skeletons "
                  f"{t['skeleton']:.2f}, search {t['search']:.2f}); "
                  f"{'validated by replay' if result.validated else 'NOT validated: ' + '; '.join(result.problems)}")
            for step in result.plan:
                print(f"  ({step['name']} {' '.join(map(_short, step['args']))})")
        else:
            why = {"exhausted": "every branch failed", "time": "time budget spent"}
            print(f"{result.scene}: no plan in {t['total']:.2f} s "
                  f"({why.get(result.stop_reason, result.stop_reason)})")
            for d, streams in result.directions.items():
                parts = [f"{st} ({', '.join(f'{r} x{n}' for r, n in rs.items())})" for st, rs in streams.items()]
                print(f"  direction {d}: failed at " + "; ".join(parts))
        st = result.stats
        print(f"  {st['iterations']} iterations, {st['nodes']} nodes, {st['skeletons_opened']}/"
              f"{st['skeletons']} skeletons opened, {st['ik_calls']} IK calls")
        for stream, reasons in result.failure.items():
            print(f"  failed {stream}: " + ", ".join(f"{r} x{n}" for r, n in reasons.items()))
    if args.tree:                   # after the answer is out: a failed write cannot hide it
        _write(args.tree, json.dumps(result.tree, indent=1))
    after_solve(args, result, args.scene)   # rendering happens after the timed solve
    return 0 if result.solved else 1


def _write(path: str, text: str) -> None:
    try:
        Path(path).write_text(text)
    except OSError as e:
        raise InputError(f"cannot write file: {e.strerror}", path) from None


def _short(v) -> str:
    return v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))


def cmd_generate(args) -> int:
    from treetamp.world.generate import FAMILIES, generate_scenes, write_scenes

    if args.family not in FAMILIES:
        raise InputError(f"unknown family {args.family!r}; expected one of {', '.join(FAMILIES)}",
                         "<command line>")
    if args.size is None:
        specs = generate_scenes(args.family, args.count, args.seed)
    elif args.family == "kitchen":
        from treetamp.world.generate_kitchen import MAX_BOXES, kitchen_scenes

        if args.size > MAX_BOXES:
            raise InputError(f"--size for kitchen is 1..{MAX_BOXES}", "<command line>")
        specs = kitchen_scenes(args.count, args.seed, args.size)
    elif args.family == "packing":
        from treetamp.world.generate_rearrange import packing_scenes

        if args.size > 9:
            raise InputError("--size for packing is 1..9", "<command line>")
        specs = packing_scenes(args.count, args.seed, args.size)
    elif args.family == "stacking":
        from treetamp.world.generate_stacking import MAX_BOXES as MAX_TOWER, stacking_scenes

        if not 2 <= args.size <= MAX_TOWER:
            raise InputError(f"--size for stacking is 2..{MAX_TOWER} (boxes in the tower)", "<command line>")
        specs = stacking_scenes(args.count, args.seed, args.size)
    elif args.family in ("sorting", "clutter", "distractors", "nonmonotonic"):
        from treetamp.world.generate_standard import size_problem, standard_scenes

        if size_problem(args.family, args.size):
            raise InputError(size_problem(args.family, args.size), "<command line>")
        specs = standard_scenes(args.family, args.count, args.seed, args.size)
    else:
        raise InputError(f"family {args.family} takes no --size (kitchen, packing, stacking, sorting, "
                         "clutter, distractors and nonmonotonic do)", "<command line>")
    paths = write_scenes(specs, args.out)
    print(f"wrote {len(paths)} scene(s) to {args.out}")
    return 0


def cmd_tasks(args) -> int:
    from treetamp.tasks import registered

    for name, task in registered().items():
        print(f"{name:10s} {task.description}")
    print("a task of your own: `treetamp solve SCENE --task path/to/task.py` (docs/GUIDE.md)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = cli_args.OneLineParser(prog="treetamp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="validate PDDL, stream and scenario files")
    p.add_argument("files", nargs="+")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("skeletons", help="top-k skeleton plans with their operator plans")
    p.add_argument("files", nargs="*", metavar="DOMAIN STREAM PROBLEM")
    p.add_argument("-k", type=cli_args.positive_int, default=10,
                   help="number of distinct skeletons (default 10)")
    p.add_argument("--builtin", metavar="NAME", help="use a shipped task instead of files: pick")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_skeletons)

    p = sub.add_parser("solve", help="plan a scene's task on the robot (built-in scene name or YAML file)")
    p.add_argument("scene")
    p.add_argument("--task", metavar="NAME|PATH",
                   help="the task to solve (default: the scene's `task:`, else pick); "
                        "`treetamp tasks` lists them; a path names a task module or folder")
    p.add_argument("--policy", default="learned", help="learned (default) or random")
    p.add_argument("--seed", type=cli_args.seed, default=0)
    p.add_argument("--time-limit", type=cli_args.positive_float, default=60.0, metavar="S")
    p.add_argument("-k", type=cli_args.positive_int, default=10, help="skeletons to generate (default 10)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--tree", metavar="FILE", type=cli_args.out_file,
                   help="write the final search tree as JSON")
    from treetamp.viz.cli import add_tree_parser, attach_replay_options
    from treetamp.viz.features_plot import add_features_parser

    attach_replay_options(p)
    p.set_defaults(func=cmd_solve)
    add_tree_parser(sub)
    add_features_parser(sub)

    from treetamp.bench.cli import add_bench_parser, add_report_parser
    from treetamp.heuristics.cli import add_datagen_parser, add_eval_parser, add_train_parser

    add_bench_parser(sub)
    add_report_parser(sub)
    add_datagen_parser(sub)
    add_train_parser(sub)
    add_eval_parser(sub)

    p = sub.add_parser("tasks", help="list the registered tasks")
    p.set_defaults(func=cmd_tasks)

    p = sub.add_parser("generate", help="write random scenes of a family")
    p.add_argument("family")
    p.add_argument("--size", type=cli_args.positive_int, metavar="N",
                   help="boxes to handle, for the families that take it (kitchen: 1-4, "
                        "packing: 1-9, sorting: 2-20 boxes, clutter: 3-18 objects (a multiple "
                        "of 3), distractors: 1-50 boxes besides 3 targets, nonmonotonic: 1-4 "
                        "pairs, stacking: 2-7 boxes in the tower)")
    p.add_argument("--count", type=cli_args.positive_int, default=20)
    p.add_argument("--seed", type=cli_args.seed, default=0)
    p.add_argument("--out", required=True, type=cli_args.out_dir)
    p.set_defaults(func=cmd_generate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from treetamp.entry import CRASHED, crash_report, interrupted, sigint_seen

    command = ["treetamp", *(sys.argv[1:] if argv is None else argv)]
    try:
        try:
            args = build_parser().parse_args(argv)   # every argument checked here: exit 2
        except SystemExit as e:                      # --help (0) or one line of bad input (2)
            return e.code if isinstance(e.code, int) else 2
        args.argv = command                          # recorded by bench
        return args.func(args)
    except InputError as e:
        print(str(e), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return interrupted()
    except BrokenPipeError:           # `treetamp ... | head`: the reader left, not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except Exception as e:  # noqa: BLE001 - a bug: one line here, the traceback in a log file
        if sigint_seen():             # a Ctrl-C that some library turned into another error
            return interrupted()
        print(crash_report(e, command), file=sys.stderr)
        return CRASHED


if __name__ == "__main__":
    sys.exit(main())
