"""Results that survive: trials.csv (one row per finished trial) and run.json.

Only the parent process writes. Each row is appended, flushed and fsynced as its trial
ends, so a run killed at any moment has lost only the trials that were still running.
A kill in the middle of a write can leave a partial last line: it is cut off when the
file is opened again (that trial simply runs again). Text cells are kept on one
physical line, so "one line = one row" holds and that repair is safe.

A trial has one row, except one rerun by `--resume` after its worker crashed: the crash row
stays (what happened is kept) and the later row is the trial's result (`current_rows`).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from treetamp.bench.trials import COLUMNS, TrialKey, row_key
from treetamp.errors import InputError

TRIALS = "trials.csv"
RUN = "run.json"


def _cell(v: Any) -> Any:
    if isinstance(v, str):
        return " | ".join(v.splitlines()) if ("\n" in v or "\r" in v) else v
    return v


def _repair_tail(path: Path) -> None:
    """Cut a partial last line (the parent was killed while writing it)."""
    with open(path, "rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)


def read_rows(path: str | Path) -> list[dict[str, str]]:
    """The rows of a trials.csv (all values as text); a partial last line is ignored."""
    path = Path(path)
    if not path.is_file():
        return []
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames is None:
        return []
    missing = [c for c in ("scene", "policy", "repeat") if c not in reader.fieldnames]
    if missing:
        raise InputError(f"not a trials file: no column {', '.join(missing)}", str(path))
    return list(reader)


def current_by_key(rows: Iterable[Mapping[str, str]]) -> dict[TrialKey, Mapping[str, str]]:
    """Each trial's last row: a rerun after a crash replaces the crash in every count."""
    return {row_key(r): r for r in rows}


def current_rows(rows: Iterable[Mapping[str, str]]) -> list[Mapping[str, str]]:
    return list(current_by_key(rows).values())


class TrialsFile:
    """Append-only writer of trials.csv."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.is_file() or self.path.stat().st_size == 0
        if not new:
            _repair_tail(self.path)
            with open(self.path, encoding="utf-8", newline="") as f:
                header = next(csv.reader(f), [])
            if tuple(header) != COLUMNS:
                raise InputError("trials.csv has other columns than this version writes "
                                 f"({len(header)} vs {len(COLUMNS)}); start a new --out folder",
                                 str(self.path))
        self._f = open(self.path, "a", encoding="utf-8", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=COLUMNS, extrasaction="ignore")
        if new:
            self._w.writeheader()
            self._sync()

    def done_keys(self) -> set[TrialKey]:
        return {row_key(r) for r in read_rows(self.path)}

    def append(self, row: Mapping[str, Any]) -> None:
        self._w.writerow({c: _cell(row.get(c, "")) for c in COLUMNS})
        self._sync()

    def _sync(self) -> None:
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if not self._f.closed:
            self._f.close()

    def __enter__(self) -> "TrialsFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ----------------------------------------------------------------- run.json


def _dist_version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _git(*args: str) -> str | None:
    """Read-only git queries (commit, dirty) from the package's source checkout, if any."""
    try:
        out = subprocess.run(["git", *args], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def versions(extra: Iterable[str] = ()) -> dict[str, Any]:
    import treetamp

    out: dict[str, Any] = {"treetamp": treetamp.__version__, "python": platform.python_version()}
    for name in ("pybullet", "kstar-planner", "numpy", "PyYAML", *extra):
        out[name] = _dist_version(name)
    commit = _git("rev-parse", "HEAD")
    if commit:
        out["git_commit"] = commit
        out["git_dirty"] = bool(_git("status", "--porcelain", "--untracked-files=no"))
    return out


def machine() -> dict[str, Any]:
    mem = None
    try:
        mem = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    except (ValueError, OSError, AttributeError):
        pass
    cpu_model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu_model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"host": socket.gethostname(), "platform": platform.platform(),
            "machine": platform.machine(), "cpu": cpu_model or platform.processor(),
            "cpus": os.cpu_count(), "cpus_usable": usable, "memory_gib": mem}


def reference_s(repeats: int = 5) -> float:
    """Median seconds of a fixed job that is no code of treetamp's: Python arithmetic and
    small and mid-sized NumPy operations, the mix a solve spends its time in. The same code
    ran 1.7-2.5x faster on one session's machine than on the last; a report with this figure
    tells a change of machine from a change of code."""
    rng = np.random.default_rng(0)
    a, v = rng.random((120, 120)), rng.random((7, 7))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        x = 0.0
        for i in range(400_000):
            x += math.sin(i * 1e-3) * 0.5
        for _ in range(10_000):
            v = np.tanh(v @ v.T * 0.1 + 0.01)
        for _ in range(300):
            a = np.tanh(a @ a * 0.01)
        times.append(time.perf_counter() - t0)
    return round(statistics.median(times), 4)


def read_run(out_dir: str | Path) -> dict[str, Any] | None:
    path = Path(out_dir) / RUN
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise InputError(f"run.json is not valid JSON: {e.msg}", str(path), e.lineno, e.colno) from None


def write_run(out_dir: str | Path, data: Mapping[str, Any]) -> None:
    """Atomically (write + rename), so a kill never leaves half a run.json."""
    path = Path(out_dir) / RUN
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def invocation(argv: list[str] | None, backend: str, workers: int, address: str | None) -> dict:
    """One entry of run.json's `invocations`: a resumed run keeps the earlier ones."""
    return {"command": argv if argv is not None else sys.argv, "cwd": os.getcwd(),
            "pid": os.getpid(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "backend": backend,
            "workers": workers, "address": address, "machine": {**machine(), "reference_s": reference_s()},
            "versions": versions(["ray"] if backend == "ray" else [])}
