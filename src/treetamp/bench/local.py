"""The local backend: N long-lived worker processes, one trial per task.

Why not multiprocessing.Pool: a worker that dies inside PyBullet (segfault, OOM kill)
makes a Pool hang and a ProcessPoolExecutor break for every task in flight, with no way
to tell which trial did it. Here each worker has its own pipe and the parent knows which
trial each one holds, so a dead worker costs exactly that trial (recorded as a crash) and
is replaced; a trial that overruns its hard timeout gets its worker killed the same way.

Workers start with 'spawn' (PyBullet clients do not survive fork) and import the planner
once; only the parent writes results.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, Iterable, Iterator

from treetamp.bench.trials import CRASH, TIMEOUT, Trial, TrialFn, TrialSettings, failed_row, run_trial


def _worker_main(conn: Connection, trial_fn: TrialFn, settings: TrialSettings, quiet: bool) -> None:
    """Loop: receive a trial, send back its row; None or a closed pipe ends the worker."""
    # Ctrl-C reaches the whole process group: the parent alone handles it (and stops us),
    # instead of every worker dying with a traceback in the middle of the terminal.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if quiet:
        # PyBullet and K* print to the C-level stdout; keep it off the progress bar.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
    from treetamp.bench import trials

    if trial_fn is trials.solve_trial:
        trials.warm_up()
    while True:
        try:
            trial = conn.recv()
        except (EOFError, OSError):     # the parent is gone
            return
        if trial is None:
            return
        row = run_trial(trial_fn, trial, settings)
        try:
            conn.send(row)
        except (BrokenPipeError, OSError):
            return


@dataclass
class _Slot:
    proc: Any
    conn: Connection
    trial: Trial | None = None
    started: float = 0.0


class LocalBackend:
    """Runs trials on `workers` local processes; yields rows in completion order."""

    def __init__(self, workers: int, trial_timeout: float | None = None, quiet: bool = True,
                 start_method: str = "spawn") -> None:
        self.workers = max(1, int(workers))
        self.trial_timeout = trial_timeout
        self.quiet = quiet
        self.ctx = mp.get_context(start_method)

    def _spawn(self, trial_fn: TrialFn, settings: TrialSettings) -> _Slot:
        parent, child = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(target=_worker_main, args=(child, trial_fn, settings, self.quiet),
                                daemon=True, name="treetamp-bench-worker")
        proc.start()
        child.close()
        return _Slot(proc, parent)

    def run(self, trials: Iterable[Trial], trial_fn: TrialFn, settings: TrialSettings
            ) -> Iterator[dict[str, Any]]:
        queue = deque(trials)
        slots = [self._spawn(trial_fn, settings) for _ in range(min(self.workers, len(queue)))]
        try:
            while queue or any(s.trial for s in slots):
                for s in slots:
                    if s.trial is None and queue:
                        s.trial, s.started = queue.popleft(), time.monotonic()
                        s.conn.send(s.trial)
                busy = [s for s in slots if s.trial is not None]
                ready = set(wait([s.conn for s in busy] + [s.proc.sentinel for s in busy],
                                 timeout=self._wait_timeout(busy)))
                for i, s in enumerate(slots):
                    if s.trial is None:
                        continue
                    row = self._collect(s, ready)
                    if row is None:
                        continue
                    yield row
                    if s.trial is None:
                        continue            # healthy worker, ready for the next trial
                    s.trial = None          # it died or hung: replace it
                    self._stop(s)
                    slots[i] = self._spawn(trial_fn, settings) if queue else s
        finally:
            for s in slots:
                self._stop(s)

    def _collect(self, s: _Slot, ready: set) -> dict[str, Any] | None:
        """The finished row of a slot, a crash/timeout row, or None while it is still working.
        After a crash/timeout the slot keeps its trial so the caller knows to replace it."""
        assert s.trial is not None
        if s.conn in ready or s.conn.poll():
            try:
                row = s.conn.recv()
            except (EOFError, OSError):
                row = None
            if row is not None:
                s.trial = None
                return row
        elapsed = time.monotonic() - s.started
        if not s.proc.is_alive():
            s.proc.join(1)
            return failed_row(s.trial, CRASH, f"worker process died (exit code {s.proc.exitcode}) "
                              "during this trial", elapsed, worker=f"local:{s.proc.pid}")
        if self.trial_timeout is not None and elapsed > self.trial_timeout:
            s.proc.kill()
            s.proc.join(5)
            return failed_row(s.trial, TIMEOUT, f"no result after {elapsed:.0f} s (hard limit "
                              f"{self.trial_timeout:.0f} s); worker killed", elapsed,
                              worker=f"local:{s.proc.pid}")
        return None

    def _wait_timeout(self, busy: list[_Slot]) -> float | None:
        if self.trial_timeout is None or not busy:
            return None
        now = time.monotonic()
        return max(0.05, min(s.started + self.trial_timeout - now for s in busy) + 0.05)

    @staticmethod
    def _stop(s: _Slot) -> None:
        try:
            if s.proc.is_alive():
                s.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        s.proc.join(2)
        if s.proc.is_alive():          # interrupted mid-trial: don't wait for it
            s.proc.kill()
            s.proc.join(2)
        s.conn.close()
