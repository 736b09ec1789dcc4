"""A live progress line on stderr: a bar, done/total, elapsed, ETA (datagen, eval-model, bench).

On a terminal the line redraws in place; elsewhere (CI logs, `make bench > log`) it prints
plain lines now and then, so a log stays readable. No dependency: a bar is a dozen lines.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO


def fmt_duration(s: float) -> str:
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class ProgressLine:
    """`done_before` counts work a resumed run already had: towards done, not towards the
    rate behind the ETA. Subclasses add their own counts through `status` and `suffix`."""

    WIDTH = 24

    def __init__(self, total: int, done_before: int = 0, label: str = "",
                 stream: TextIO | None = None, tty: bool | None = None, enabled: bool = True,
                 every_s: float = 30.0) -> None:
        self.total, self.done, self.label = total, done_before, label
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.enabled = enabled
        self.every_s = every_s
        self._note = ""
        self._start = time.monotonic()
        self._new = 0
        self._last_print = 0.0
        self._last_step = -1
        if self.enabled and not self.tty:
            self._line(self.render())
        elif self.enabled:
            self.stream.write(self.render())
            self.stream.flush()

    def status(self) -> str:
        """Text between the counts and the clock (e.g. "solved 98%  ")."""
        return ""

    def suffix(self) -> str:
        """Text after the ETA: by default the last item's note."""
        return f"  {self._note}" if self._note else ""

    def render(self) -> str:
        pct = self.done / self.total if self.total else 1.0
        fill = int(self.WIDTH * pct)
        bar = "#" * fill + "-" * (self.WIDTH - fill)
        elapsed = time.monotonic() - self._start
        left = self.total - self.done
        if left <= 0:
            eta = "done"
        elif self._new:
            eta = "ETA " + fmt_duration(elapsed / self._new * left)
        else:
            eta = "ETA ?"
        label = f"{self.label} " if self.label else ""
        return (f"{label}[{bar}] {self.done}/{self.total}  {self.status()}"
                f"{fmt_duration(elapsed)} elapsed  {eta}{self.suffix()}")

    def advance(self, n: int = 1, note: str = "") -> None:
        self.done += n
        self._new += n
        self._note = note
        self.redraw()

    def redraw(self) -> None:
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
        """A message above the bar, without breaking the bar."""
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
