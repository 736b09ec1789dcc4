"""`run_bench`: scenes x policies x repeats on a backend, rows appended as trials end.

The parent plans every trial, drops those already in trials.csv (resume), hands the rest to
a backend and writes each row it gets back. Backends only run trials; they never write.
"""
from __future__ import annotations

import math
import numbers
import os
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

from treetamp.bench import lock, results
from treetamp.bench.progress import Progress, truthy
from treetamp.bench.scenes import resolve_scenes
from treetamp.bench.trials import (BENCH_FAILURES, CRASH, Trial, TrialFn, TrialKey, TrialSettings,
                                   plan_trials, row_key, solve_trial)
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
        """Every number before anything runs (or is created): a NaN budget compares False with
        everything, so `<= 0` alone lets it through."""
        _positive_seconds("--time-limit", self.time_limit)
        for flag, value, least in (("--repeats", self.repeats, 1), ("--count", self.count, 1),
                                   ("-k", self.k, 1), ("--scene-seed", self.scene_seed, 0)):
            _at_least(flag, value, least)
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

    def check(self) -> None:
        if self.backend not in ("local", "ray"):
            raise InputError(f"unknown backend {self.backend!r}; expected local or ray", CLI)
        _at_least("--workers", self.workers, 1)
        if self.trial_timeout is not None:
            _positive_seconds("--trial-timeout", self.trial_timeout)


def _at_least(flag: str, value: object, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise InputError(f"{flag} must be a whole number of at least {least}, got {value}", CLI)


def _positive_seconds(flag: str, value: object) -> None:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0):      # type: ignore[arg-type]
        raise InputError(f"{flag} must be a positive, finite number of seconds, got {value}", CLI)


@dataclass
class BenchSummary:
    out_dir: Path
    planned: int
    already_done: int
    ran: int
    solved: int                 # over all rows of the run, resumed ones included
    bench_failures: int         # errors, crashes and timeouts in this invocation
    elapsed_s: float
    rerun_crashed: int = 0      # trials rerun because their worker crashed once
    stay_crashed: int = 0       # trials that crashed twice: kept as crashes, not rerun
    killed_before: bool = False  # the previous invocation had been killed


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
    """Every check that needs no folder first; then the folder's lock for the whole run, so
    that what is done and what to run are decided by the only writer."""
    execution = execution or Execution()
    config.check()
    execution.check()
    if trial_fn is solve_trial:
        check_policies(config.policies)
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create the --out folder: {e.strerror}", str(out)) from None
    with lock.hold(out):
        return _run_locked(out, config, execution, trial_fn, argv, progress_stream or sys.stderr)


def _run_locked(out: Path, config: BenchConfig, execution: Execution, trial_fn: TrialFn,
                argv: list[str] | None, stream: TextIO) -> BenchSummary:
    trials_path = out / results.TRIALS
    previous = results.read_run(out)
    rows = results.read_rows(trials_path)
    # We hold the lock, so a run.json still saying "running" has no live writer behind it.
    killed = previous is not None and previous.get("status") == "running"
    if killed:
        _mark_killed(out, previous, len(rows))
    if not execution.resume and (rows or previous):
        raise InputError("this folder already holds a bench run: pass --resume to run what is "
                         "missing, or choose another --out", str(out))
    if previous and rows:
        _same_budget(previous.get("config", {}), config, out)
    config = replace(config, scenes=_absolute(config.scenes))
    scenes = resolve_scenes(config.scenes, out, config.count, config.scene_seed)
    planned = plan_trials(scenes, config.policies, config.repeats)

    writer = results.TrialsFile(trials_path)
    todo, rerun, stay, solved_before = _what_to_run(planned, results.read_rows(trials_path))

    settings = config.settings()
    timeout = execution.trial_timeout or 2 * config.time_limit + 60.0
    run_info: dict[str, Any] = dict(previous or {})
    run_info.update(format=FORMAT, config=asdict(config), settings=settings.to_json(),
                    trial_timeout_s=timeout, trials_planned=len(planned),
                    scenes=len(scenes), status="running")
    inv = results.invocation(argv, execution.backend, execution.workers, execution.address)
    inv["trials_to_run"] = len(todo)
    if rerun:
        inv["crashed_rerun"] = len(rerun)
    run_info.setdefault("invocations", []).append(inv)
    results.write_run(out, run_info)

    _say_crashes(rerun, stay)
    already = len(planned) - len(todo)
    if already:
        print(f"resuming: {already} of {len(planned)} trials already done", file=stream)
    progress = Progress(len(planned), already, solved_before, stream=stream,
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
    return BenchSummary(out, len(planned), already, ran, progress.solved, failures,
                        time.monotonic() - t0, rerun_crashed=len(rerun),
                        stay_crashed=len(stay), killed_before=killed)


def _what_to_run(planned: list[Trial], rows: list[dict[str, str]]
                 ) -> tuple[list[Trial], list[TrialKey], list[TrialKey], int]:
    """(trials to run, crashed ones among them, crashed twice and left, solved so far).

    A trial's last row is the one that counts. A worker crash (a segfault, the OOM killer)
    may owe nothing to the trial, so it is rerun, but once only: a second crash is the
    trial's own answer. Errors and timeouts are not rerun (an exception repeats; a hang
    would cost the hard limit again)."""
    current = results.current_by_key(rows)
    crashes = Counter(row_key(r) for r in rows if r.get("stop_reason") == CRASH)
    planned_keys = [t.key for t in planned]
    crashed = [k for k in planned_keys if k in current and current[k].get("stop_reason") == CRASH]
    rerun = [k for k in crashed if crashes[k] == 1]
    stay = [k for k in crashed if crashes[k] > 1]
    done = set(current) - set(rerun)
    todo = [t for t in planned if t.key not in done]
    solved = sum(truthy(current[k].get("solved")) for k in planned_keys if k in done)
    return todo, rerun, stay, solved


def _mark_killed(out: Path, run_info: dict[str, Any], n_rows: int) -> None:
    """Record in run.json that the last invocation died without its `finally` (SIGKILL, a
    lost machine) and say so; its finished rows stay: they were fsynced as they came."""
    invs = run_info.get("invocations") or [{}]
    last = invs[-1]
    kept = max(0, n_rows - sum(int(i.get("trials_run", 0)) for i in invs[:-1]))
    last.update(status="killed", trials_run=kept,
                killed_noticed=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    run_info["status"] = "killed"
    results.write_run(out, run_info)
    who = f" (pid {last['pid']})" if last.get("pid") else ""
    print(f"{out}: the previous bench{who} was killed before it ended; its {kept} finished "
          "trial(s) are kept and run.json now says killed", flush=True)


def _say_crashes(rerun: list[TrialKey], stay: list[TrialKey]) -> None:
    if rerun:
        print(f"rerunning {len(rerun)} trial(s) whose worker crashed (once: a trial that crashes "
              f"again stays crashed): {_names(rerun)}", flush=True)
    if stay:
        print(f"{len(stay)} trial(s) crashed twice and stay crashed (not rerun): {_names(stay)}",
              flush=True)


def _names(keys: list[TrialKey], most: int = 6) -> str:
    shown = ", ".join(f"{s} #{r} {p}" for s, p, r in keys[:most])
    return shown + (f" and {len(keys) - most} more" if len(keys) > most else "")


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
