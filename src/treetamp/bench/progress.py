"""A live progress line on stderr: done/total, success so far, ETA.

On a terminal the line redraws in place; elsewhere (CI logs, `make bench > log`) it prints
plain lines now and then, so a log stays readable. No dependency: a bar is a dozen lines.
"""
from __future__ import annotations

import sys
import time
from typing import Any, Mapping, TextIO


def _fmt_duration(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class Progress:
    """Counts rows as they arrive. `done_before`/`solved_before` are a resumed run's rows:
    they count towards done and success, but not towards the rate behind the ETA."""

    WIDTH = 24

    def __init__(self, total: int, done_before: int = 0, solved_before: int = 0,
                 stream: TextIO | None = None, tty: bool | None = None, enabled: bool = True,
                 every_s: float = 30.0) -> None:
        self.total, self.done, self.solved = total, done_before, solved_before
        self.failed_runs = 0          # crashes, errors, hangs: worth seeing while it runs
        self._messages: set[str] = set()   # each distinct error is shown once, not per trial
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.enabled = enabled
        self.every_s = every_s
        self._start = time.monotonic()
        self._new = 0
        self._last_print = 0.0
        self._last_step = -1
        if self.enabled and not self.tty:
            self._line(self.render())
        elif self.enabled:
            self.stream.write(self.render())
            self.stream.flush()

    def render(self) -> str:
        pct = self.done / self.total if self.total else 1.0
        fill = int(self.WIDTH * pct)
        bar = "#" * fill + "-" * (self.WIDTH - fill)
        succ = f"{100 * self.solved / self.done:.0f}%" if self.done else "-"
        elapsed = time.monotonic() - self._start
        left = self.total - self.done
        if left == 0:
            eta = "done"
        elif self._new:
            eta = "ETA " + _fmt_duration(elapsed / self._new * left)
        else:
            eta = "ETA ?"
        errs = f"  errors {self.failed_runs}" if self.failed_runs else ""
        return (f"[{bar}] {self.done}/{self.total}  solved {succ}  "
                f"{_fmt_duration(elapsed)} elapsed  {eta}{errs}")

    def update(self, row: Mapping[str, Any]) -> None:
        from treetamp.bench.trials import BENCH_FAILURES

        self.done += 1
        self._new += 1
        self.solved += _truthy(row.get("solved"))
        if row.get("stop_reason") in BENCH_FAILURES:
            self.failed_runs += 1
            msg = f"{row.get('policy')}: {row.get('stop_reason')}: {row.get('error')}"
            if msg not in self._messages:
                self._messages.add(msg)
                self.note(f"{row.get('scene')} #{row.get('repeat')} {msg}"
                          + (" (shown once; the run goes on)" if row.get('stop_reason') == 'error' else ""))
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\x1b[2K" + self.render())
            self.stream.flush()
            return
        # Plain mode: a line per 5 % step, at most every `every_s` otherwise, and the last.
        step = int(20 * self.done / self.total) if self.total else 20
        now = time.monotonic()
        if step != self._last_step or now - self._last_print >= self.every_s or self.done == self.total:
            self._last_step = step
            self._line(self.render())

    def note(self, text: str) -> None:
        """A message above the bar (a crashed trial), without breaking the bar."""
        if not self.enabled:
            return
        if self.tty:
            self.stream.write("\r\x1b[2K" + text + "\n" + self.render())
            self.stream.flush()
        else:
            self._line(text)

    def _line(self, text: str) -> None:
        self._last_print = time.monotonic()
        self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _truthy(v: Any) -> bool:
    return v is True or str(v).strip().lower() in ("true", "1", "yes")
