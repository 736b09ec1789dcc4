"""`run_bench`: scenes x policies x repeats on a backend, rows appended as trials end.

The parent plans every trial, drops those already in trials.csv (resume), hands the rest to
a backend and writes each row it gets back. Backends only run trials; they never write.
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

from treetamp.bench import results
from treetamp.bench.progress import Progress, _truthy
from treetamp.bench.scenes import resolve_scenes
from treetamp.bench.trials import (BENCH_FAILURES, TrialFn, TrialSettings, plan_trials, row_key,
                                   solve_trial)
from treetamp.errors import InputError

CLI = "<command line>"
FORMAT = 1


def default_workers() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


@dataclass
class BenchConfig:
    """What defines the set of trials (stored in run.json; `--resume` reuses it)."""

    scenes: list[str] = field(default_factory=lambda: ["open", "blocked", "unreachable", "cluttered"])
    count: int = 40
    scene_seed: int = 0
    policies: list[str] = field(default_factory=lambda: ["random"])
    repeats: int = 5
    time_limit: float = 60.0
    k: int = 10

    def settings(self) -> TrialSettings:
        return TrialSettings(time_limit=self.time_limit, k=self.k)

    def check(self) -> None:
        if self.repeats < 1:
            raise InputError("--repeats must be at least 1", CLI)
        if self.time_limit <= 0:
            raise InputError("--time-limit must be positive", CLI)
        if not self.policies:
            raise InputError("--policies is empty", CLI)
        if len(set(self.policies)) != len(self.policies):
            raise InputError(f"a policy is named twice in --policies {','.join(self.policies)}", CLI)


@dataclass
class Execution:
    """How this invocation runs (not stored as the run's definition; may change on resume)."""

    backend: str = "local"
    workers: int = field(default_factory=default_workers)
    address: str | None = None
    trial_timeout: float | None = None      # None: 2 x time limit + 60 s
    resume: bool = False
    progress: bool = True


@dataclass
class BenchSummary:
    out_dir: Path
    planned: int
    already_done: int
    ran: int
    solved: int                 # over all rows of the run, resumed ones included
    bench_failures: int         # errors, crashes and timeouts in this invocation
    elapsed_s: float


def check_policies(policies: list[str]) -> None:
    """Unknown names are refused up front: a typo would waste a whole run."""
    from treetamp.planner import check_policy

    for p in policies:
        try:
            check_policy(p)
        except InputError as e:
            raise InputError(e.message, CLI) from None


def run_bench(out_dir: str | Path, config: BenchConfig, execution: Execution | None = None,
              trial_fn: TrialFn = solve_trial, argv: list[str] | None = None,
              progress_stream: TextIO | None = None) -> BenchSummary:
    execution = execution or Execution()
    config.check()
    out = Path(out_dir)
    trials_path = out / results.TRIALS
    previous = results.read_run(out)
    if not execution.resume and (results.read_rows(trials_path) or previous):
        raise InputError("this folder already holds a bench run: pass --resume to run what is "
                         "missing, or choose another --out", str(out))
    if execution.backend not in ("local", "ray"):
        raise InputError(f"unknown backend {execution.backend!r}; expected local or ray", CLI)
    if execution.workers < 1:
        raise InputError("--workers must be at least 1", CLI)
    if previous and results.read_rows(trials_path):
        _same_budget(previous.get("config", {}), config, out)
    if trial_fn is solve_trial:
        check_policies(config.policies)
    config = replace(config, scenes=_absolute(config.scenes))
    out.mkdir(parents=True, exist_ok=True)
    scenes = resolve_scenes(config.scenes, out, config.count, config.scene_seed)
    planned = plan_trials(scenes, config.policies, config.repeats)

    writer = results.TrialsFile(trials_path)
    done_rows = results.read_rows(trials_path)
    done = {row_key(r) for r in done_rows}
    todo = [t for t in planned if t.key not in done]
    planned_keys = {t.key for t in planned}
    solved_before = sum(_truthy(r.get("solved")) for r in done_rows if row_key(r) in planned_keys)

    settings = config.settings()
    timeout = execution.trial_timeout or 2 * config.time_limit + 60.0
    run_info: dict[str, Any] = dict(previous or {})
    run_info.update(format=FORMAT, config=asdict(config), settings=settings.to_json(),
                    trial_timeout_s=timeout, trials_planned=len(planned),
                    scenes=len(scenes), status="running")
    inv = results.invocation(argv, execution.backend, execution.workers, execution.address)
    inv["trials_to_run"] = len(todo)
    run_info.setdefault("invocations", []).append(inv)
    results.write_run(out, run_info)

    stream = progress_stream or sys.stderr
    if done:
        print(f"resuming: {len(planned) - len(todo)} of {len(planned)} trials already done",
              file=stream)
    progress = Progress(len(planned), len(planned) - len(todo), solved_before, stream=stream,
                        enabled=execution.progress)
    backend = _backend(execution, timeout)
    t0, ran, failures, status = time.monotonic(), 0, 0, "interrupted"
    try:
        for row in backend.run(todo, trial_fn, settings):
            writer.append(row)
            ran += 1
            failures += row.get("stop_reason") in BENCH_FAILURES
            progress.update(row)
        status = "finished"
    finally:
        progress.close()
        writer.close()
        inv.update(finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"), trials_run=ran,
                   elapsed_s=round(time.monotonic() - t0, 2), status=status)
        if execution.backend == "ray":
            inv["ray_cluster"] = getattr(backend, "cluster", {})
        run_info["status"] = status
        results.write_run(out, run_info)
    return BenchSummary(out, len(planned), len(planned) - len(todo), ran,
                        progress.solved, failures,
                        time.monotonic() - t0)


def _same_budget(stored: dict, config: BenchConfig, out: Path) -> None:
    """A resumed run may add scenes, policies or repeats, but not change what a trial is:
    rows under two time limits would be mixed in one table."""
    for name in ("time_limit", "k"):
        if name in stored and float(stored[name]) != float(getattr(config, name)):
            flag = "--time-limit" if name == "time_limit" else "-k"
            raise InputError(f"this run's trials used {flag} {stored[name]}; resuming with "
                             f"{getattr(config, name)} would mix two budgets in one table "
                             "(start a new --out folder)", str(out))


def _absolute(scenes: list[str]) -> list[str]:
    """Folder and file arguments as absolute paths in run.json, so `--resume` works from
    any directory; family and built-in names stay names."""
    return [str(Path(s).resolve()) if Path(s).exists() else s for s in scenes]


def _backend(execution: Execution, timeout: float):
    if execution.backend == "ray":
        from treetamp.bench.ray_backend import RayBackend

        return RayBackend(execution.address, trial_timeout=timeout)
    from treetamp.bench.local import LocalBackend

    return LocalBackend(execution.workers, trial_timeout=timeout)
