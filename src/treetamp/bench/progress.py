"""The bench's progress line: done/total, success so far, ETA, and trials that broke."""
from __future__ import annotations

from typing import Any, Mapping

from treetamp.progress import ProgressLine


class Progress(ProgressLine):
    """Counts rows as they arrive. `done_before`/`solved_before` are a resumed run's rows:
    they count towards done and success, but not towards the rate behind the ETA."""

    def __init__(self, total: int, done_before: int = 0, solved_before: int = 0, **kw: Any) -> None:
        self.solved = solved_before
        self.failed_runs = 0          # crashes, errors, hangs: worth seeing while it runs
        self._messages: set[str] = set()   # each distinct error is shown once, not per trial
        super().__init__(total, done_before=done_before, **kw)

    def status(self) -> str:
        succ = f"{100 * self.solved / self.done:.0f}%" if self.done else "-"
        return f"solved {succ}  "

    def suffix(self) -> str:
        return f"  errors {self.failed_runs}" if self.failed_runs else ""

    def update(self, row: Mapping[str, Any]) -> None:
        from treetamp.bench.trials import BENCH_FAILURES

        self.done += 1
        self._new += 1
        self.solved += truthy(row.get("solved"))
        if row.get("stop_reason") in BENCH_FAILURES:
            self.failed_runs += 1
            msg = f"{row.get('policy')}: {row.get('stop_reason')}: {row.get('error')}"
            if msg not in self._messages:
                self._messages.add(msg)
                self.note(f"{row.get('scene')} #{row.get('repeat')} {msg}"
                          + (" (shown once; the run goes on)" if row.get('stop_reason') == 'error' else ""))
        self.redraw()


def truthy(v: Any) -> bool:
    return v is True or str(v).strip().lower() in ("true", "1", "yes")
