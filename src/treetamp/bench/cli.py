"""The `bench` and `report` subcommands; the main cli wires them with add_*_parser(sub).

Options that define the set of trials default to None here, so that `--resume` can tell
what was given: a resumed run takes the stored definition from run.json and applies only
the options given again (adding a policy or raising --count extends the run; every trial
already in trials.csv is kept and not rerun).
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import asdict, fields

from treetamp.errors import InputError

CLI = "<command line>"
DEFINING = ("scenes", "count", "scene_seed", "policies", "repeats", "time_limit", "k")


def _policies(text: str) -> list[str]:
    names = [p.strip() for p in text.replace(" ", ",").split(",") if p.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list, e.g. random,learned")
    return names


def add_bench_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "bench", help="run scenes x policies x repeats, one CSV row per trial",
        description="Benchmark the planner: every scene approached --repeats times with seeds "
                    "from (scene, repeat), every policy on the same trials. Rows are appended "
                    "to OUT/trials.csv as trials end; --resume runs only what is missing. One "
                    "bench at a time writes to an --out folder (OUT/bench.lock).")
    p.add_argument("--scenes", nargs="+", metavar="FAMILY|DIR|FILE",
                   help="families to generate (open blocked unreachable cluttered; the default "
                        "is all four), folders of *.yaml scene files, or scene files")
    p.add_argument("--count", type=int, help="scenes generated per family (default 40)")
    p.add_argument("--scene-seed", type=int, help="seed of the scene generator (default 0)")
    p.add_argument("--policies", type=_policies, metavar="P[,P...]",
                   help="comma-separated policies (default random); a known policy that "
                        "cannot run yet (learned) is recorded as failed trials, with a warning")
    p.add_argument("--repeats", type=int, help="seeds per scene (default 5)")
    p.add_argument("--time-limit", type=float, metavar="S", help="budget per trial (default 60)")
    p.add_argument("-k", type=int, help="skeletons per trial (default 10)")
    p.add_argument("--workers", type=int, help="local worker processes (default: usable CPUs)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", help="Ray cluster address (default: RAY_ADDRESS, a cluster "
                                     "started with `ray start`, else a new local instance)")
    p.add_argument("--trial-timeout", type=float, metavar="S",
                   help="hard limit per trial before its worker is killed (default 2 x "
                        "time limit + 60)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in --out: what is missing, and once more each trial "
                        "whose worker crashed")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--report", action="store_true", help="write OUT/report.md when done")
    p.add_argument("--out", required=True, metavar="DIR")
    p.set_defaults(func=cmd_bench)
    return p


def add_report_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("report", help="report.md and box plots from a bench folder")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--no-plots", action="store_true", help="tables only (no matplotlib)")
    p.set_defaults(func=cmd_report)
    return p


def bench_config(args: argparse.Namespace):
    """The run's definition: stored (when resuming) or defaults, then what was given."""
    from treetamp.bench import results
    from treetamp.bench.runner import BenchConfig

    base = BenchConfig()
    stored = results.read_run(args.out) if args.resume else None
    if stored and stored.get("config"):
        known = {f.name for f in fields(BenchConfig)}
        base = BenchConfig(**{k: v for k, v in stored["config"].items() if k in known})
    values = asdict(base)
    for name in DEFINING:
        given = getattr(args, name, None)
        if given is not None:
            values[name] = given
    return BenchConfig(**values)


def cmd_bench(args: argparse.Namespace) -> int:
    from treetamp.bench.runner import Execution, default_workers, run_bench

    if args.address and args.backend != "ray":
        raise InputError("--address is for --backend ray", CLI)
    if args.workers is not None and args.backend == "ray":
        raise InputError("--workers is for the local backend; Ray uses the cluster's CPUs", CLI)
    config = bench_config(args)
    # `--workers 0` must reach the check (refused), not fall back to every CPU.
    workers = default_workers() if args.workers is None else args.workers
    execution = Execution(backend=args.backend, workers=workers,
                          address=args.address, trial_timeout=args.trial_timeout,
                          resume=args.resume, progress=not args.no_progress)
    # The command as typed, for run.json: main() below records it; under the main cli,
    # sys.argv is the treetamp command itself.
    command = getattr(args, "argv", None) or ["treetamp", *sys.argv[1:]]
    summary = run_bench(args.out, config, execution, argv=command)
    total_done = summary.already_done + summary.ran
    print(f"{summary.ran} trial(s) run in {summary.elapsed_s:.1f} s"
          + (f" ({summary.already_done} already done)" if summary.already_done else "")
          + f"; solved {summary.solved}/{total_done}"
          + (f"; {summary.bench_failures} lost to errors, crashes or timeouts"
             if summary.bench_failures else "")
          + f"; rows in {summary.out_dir / 'trials.csv'}")
    if args.report:
        from treetamp.bench.report import build_report

        print(f"wrote {build_report(args.out)}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from treetamp.bench.report import build_report

    if not Path(args.dir).is_dir():
        raise InputError("no such bench folder", args.dir)
    try:
        path = build_report(args.dir, plots_too=not args.no_plots)
    except ImportError as e:
        raise InputError(f"plots need matplotlib ({e.name} missing): pip install "
                         "'matplotlib==3.11.2', or pass --no-plots", CLI) from None
    print(f"wrote {path}")
    return 0
