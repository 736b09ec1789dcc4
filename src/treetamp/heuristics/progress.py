"""A dependency-free progress bar with an ETA, on stderr (a carriage-return line on a tty)."""
from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: int, label: str, done: int = 0, quiet: bool = False, stream=None) -> None:
        self.total, self.label, self.done, self.quiet = total, label, done, quiet
        self.start_done = done
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last = 0.0
        self._draw("")

    def _draw(self, note: str, force: bool = False) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if not force and not self.tty and now - self._last < 5.0 and self.done < self.total:
            return
        self._last = now
        el = now - self.t0
        rate = (self.done - self.start_done) / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac)
        eta_s = "?" if eta != eta else f"{int(eta) // 60}:{int(eta) % 60:02d}"
        line = (f"{self.label} [{bar:<30s}] {self.done}/{self.total} {100 * frac:3.0f}% "
                f"elapsed {int(el) // 60}:{int(el) % 60:02d} eta {eta_s} {note}")
        self.stream.write(("\r" + line[:150] + " " * 4) if self.tty else line + "\n")
        self.stream.flush()

    def update(self, n: int = 1, note: str = "") -> None:
        self.done += n
        self._draw(note)

    def close(self) -> None:
        self._draw("done", force=True)
        if self.tty and not self.quiet:
            self.stream.write("\n")
