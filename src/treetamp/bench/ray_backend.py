"""The Ray backend: the same trials, the same trial function, on a Ray cluster.

`address=None` follows Ray's own rule: RAY_ADDRESS or a cluster started on this machine
with `ray start`, else a fresh local instance (what the tests use). Every node needs the
same treetamp installed; scene files need not be shared: each task carries its scene's
text and a worker that cannot read the path writes it to its own temp folder first (so
solve still loads from a file and the timing means the same as locally).

Ray reuses its worker processes, so the planner is imported once per worker. At most one
task per cluster CPU is in flight: the hard timeout measures from submission, which is
then close to the start.
"""
from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Iterable, Iterator

from treetamp.bench.trials import (CRASH, TIMEOUT, Trial, TrialFn, TrialSettings, failed_row,
                                   run_trial)
from treetamp.errors import InputError


def _ray_task(trial_fn: TrialFn, trial: Trial, settings: TrialSettings, text: str | None
              ) -> dict[str, Any]:
    """Runs on a Ray worker."""
    original = trial.path
    if text is not None and not os.path.isfile(original):
        folder = Path(tempfile.gettempdir()) / f"treetamp-bench-{os.getpid()}"
        folder.mkdir(exist_ok=True)
        local = folder / f"{trial.scene}.yaml"
        if not local.is_file():
            local.write_text(text, encoding="utf-8")
        trial = dataclasses.replace(trial, path=str(local))
    from treetamp.bench import trials

    if trial_fn is trials.solve_trial:
        trials.warm_up()              # cached by Python after the worker's first task
    row = run_trial(trial_fn, trial, settings)
    row["scene_file"] = original
    return row


def _scene_text(path: str) -> str | None:
    p = Path(path)
    return p.read_text(encoding="utf-8") if p.is_file() else None   # None: a built-in name


class RayBackend:
    def __init__(self, address: str | None = None, trial_timeout: float | None = None,
                 max_in_flight: int | None = None) -> None:
        self.address = address
        self.trial_timeout = trial_timeout
        self.max_in_flight = max_in_flight
        self.cluster: dict[str, Any] = {}

    def _init(self):
        try:
            import ray
        except ImportError:
            raise InputError("--backend ray needs the ray package: pip install 'ray==2.60.0'",
                             "<command line>") from None
        started = False
        if not ray.is_initialized():
            try:
                ray.init(address=self.address, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise InputError(f"cannot connect to Ray at {self.address or 'the default address'}: "
                                 f"{e}", "<command line>") from None
            started = True
        self.cluster = {k: v for k, v in ray.cluster_resources().items() if not k.startswith("node:")}
        self.cluster["nodes"] = len([n for n in ray.nodes() if n.get("Alive")])
        return ray, started

    def run(self, trials: Iterable[Trial], trial_fn: TrialFn, settings: TrialSettings
            ) -> Iterator[dict[str, Any]]:
        pending = list(trials)
        if not pending:
            return
        ray, started = self._init()
        try:
            task = ray.remote(num_cpus=1, max_retries=0)(_ray_task)
            window = self.max_in_flight or max(1, int(self.cluster.get("CPU", 1)))
            texts: dict[str, str | None] = {}
            flight: dict[Any, tuple[Trial, float]] = {}
            pending.reverse()                       # pop() from the end keeps the plan's order
            while pending or flight:
                while pending and len(flight) < window:
                    t = pending.pop()
                    if t.path not in texts:
                        texts[t.path] = _scene_text(t.path)
                    ref = task.remote(trial_fn, t, settings, texts[t.path])
                    flight[ref] = (t, time.monotonic())
                done, _ = ray.wait(list(flight), num_returns=1, timeout=self._wait_timeout(flight))
                for ref in done:
                    t, t0 = flight.pop(ref)
                    yield self._get(ray, ref, t, t0)
                if not done and self.trial_timeout is not None:
                    yield from self._cancel_overdue(ray, flight)
        finally:
            if started:
                ray.shutdown()

    def _get(self, ray, ref, t: Trial, t0: float) -> dict[str, Any]:
        try:
            return ray.get(ref)
        except ray.exceptions.TaskCancelledError:
            return failed_row(t, TIMEOUT, f"no result within the hard limit of "
                              f"{self.trial_timeout:.0f} s; Ray task cancelled",
                              time.monotonic() - t0, worker="ray")
        except ray.exceptions.RayError as e:       # worker died, node lost, ...
            msg = " ".join(str(e).split())[:500]
            return failed_row(t, CRASH, f"{type(e).__name__}: {msg}", time.monotonic() - t0,
                              worker="ray")

    def _cancel_overdue(self, ray, flight: dict) -> Iterator[dict[str, Any]]:
        now = time.monotonic()
        for ref, (t, t0) in list(flight.items()):
            if now - t0 > self.trial_timeout:
                ray.cancel(ref, force=True)
                flight.pop(ref)
                yield failed_row(t, TIMEOUT, f"no result after {now - t0:.0f} s (hard limit "
                                 f"{self.trial_timeout:.0f} s); Ray task cancelled", now - t0,
                                 worker="ray")

    def _wait_timeout(self, flight: dict) -> float | None:
        if self.trial_timeout is None:
            return None
        now = time.monotonic()
        return max(0.05, min(t0 + self.trial_timeout - now for _, t0 in flight.values()) + 0.05)
