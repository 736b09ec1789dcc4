"""One writer per bench folder: an exclusive flock on OUT/bench.lock for the whole run.

Two benches on one --out (a run and its `--resume` started side by side) would both plan the
same missing trials and append both rows. flock, not a pid file: the kernel drops the lock
when its holder dies however it dies (SIGKILL included), so a killed run never leaves a
folder locked. The pid written into the file only names the holder in the refusal.

The file is never deleted: removing it would let a newcomer lock a fresh inode while the
holder still locks the old one. Workers do not inherit the descriptor (Python opens it
non-inheritable and spawn closes the rest), so an orphaned worker cannot keep the lock.
"""
from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from treetamp.errors import InputError

LOCK = "bench.lock"


def _holder(path: Path) -> str:
    try:
        pid = path.read_text(encoding="utf-8").strip()
    except OSError:
        pid = ""
    return f"pid {pid}" if pid.isdigit() else "pid unknown"


@contextmanager
def hold(out_dir: str | Path) -> Iterator[Path]:
    """Hold the folder's lock for the body; a second holder gets an InputError (exit 2)."""
    path = Path(out_dir) / LOCK
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(f"another bench ({_holder(path)}) is writing to this folder; "
                             "wait for it to end or choose another --out", str(out_dir)) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)         # no stale pid once released normally
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
