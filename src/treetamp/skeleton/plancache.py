"""An exact cache of top-k planner answers: in memory for the process, and on disk.

Generated scenes of one family often pose the same symbolic problem (same box and table
names, same goal), and a bench worker solves many of them; K* is deterministic, so its answer
to the same input can be reused. The key is a SHA-256 over everything the answer depends on:
the full domain and problem text, k, the heuristic, the kstar-planner version and the size and
mtime of the planner files actually run (a rebuilt wheel misses). Errors and timeouts are never
stored.

Disk entries live under $XDG_CACHE_HOME/treetamp/kstar (default ~/.cache/treetamp/kstar), one
small JSON file per key, written atomically so that parallel workers may share it. A file that
cannot be read or does not carry its own key is a miss. The translator's output.sas is kept
in memory for a few texts, since the doubling loop asks K* the same question with a larger k.
TREETAMP_NO_CACHE=1 turns off all of it: memory, disk and output.sas reuse.
"""
from __future__ import annotations

import json
import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

try:
    from _sha256 import sha256       # hashlib's OpenSSL binding costs ~2 ms of a cold start
except ImportError:
    from hashlib import sha256

FORMAT = 1                   # bump when the stored layout or what the key covers changes
MEMORY_ENTRIES = 512
DISK_ENTRIES = 2000          # past this, a write drops the least recently written tenth
TRANSLATIONS = 8             # output.sas texts kept for the doubling loop's next call
_memory: OrderedDict[str, dict[str, Any]] = OrderedDict()
_translations: OrderedDict[str, str] = OrderedDict()
_memory_lock = threading.Lock()


def enabled() -> bool:
    return os.environ.get("TREETAMP_NO_CACHE", "").strip() not in ("1", "true", "yes", "on")


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "treetamp" / "kstar"


def make_key(planner_id: str, heuristic: str, k: int, domain: str, problem: str) -> str:
    h = sha256()
    for part in (str(FORMAT), planner_id, heuristic, str(k), domain, problem):
        data = part.encode()
        # Length-prefixed, so no two different inputs concatenate to the same bytes.
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def get(key: str) -> dict[str, Any] | None:
    """The stored answer for `key` (a JSON-able dict), or None."""
    if not enabled():
        return None
    with _memory_lock:
        entry = _memory.get(key)
        if entry is not None:
            _memory.move_to_end(key)
            return entry
    try:
        entry = json.loads((cache_dir() / f"{key}.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key:
        return None
    _remember(key, entry)
    return entry


def put(key: str, entry: dict[str, Any]) -> None:
    if not enabled():
        return
    entry = {**entry, "key": key}
    _remember(key, entry)
    import tempfile       # only on a write: a cold hit need not import it

    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-", suffix=".json")
    except OSError:
        return           # a read-only disk only costs the reuse, never the answer
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(entry, f)
        os.replace(tmp, directory / f"{key}.json")
    except OSError:
        Path(tmp).unlink(missing_ok=True)
        return
    _prune(directory)


def get_translation(key: str) -> str | None:
    """output.sas of a text translated before in this process (memory only: it is large
    and cheap to remake, and only the doubling loop asks for it again)."""
    if not enabled():
        return None
    with _memory_lock:
        return _translations.get(key)


def put_translation(key: str, sas: str) -> None:
    if not enabled():
        return
    with _memory_lock:
        _translations[key] = sas
        _translations.move_to_end(key)
        while len(_translations) > TRANSLATIONS:
            _translations.popitem(last=False)


def clear_memory() -> None:
    with _memory_lock:
        _memory.clear()
        _translations.clear()


def _remember(key: str, entry: dict[str, Any]) -> None:
    with _memory_lock:
        _memory[key] = entry
        _memory.move_to_end(key)
        while len(_memory) > MEMORY_ENTRIES:
            _memory.popitem(last=False)


def _prune(directory: Path) -> None:
    """Bound the disk cache; runs on writes only, which follow a planner call anyway."""
    try:
        files = [(e.stat().st_mtime, e.path) for e in os.scandir(directory)
                 if e.name.endswith(".json") and not e.name.startswith(".")]
    except OSError:
        return
    if len(files) <= DISK_ENTRIES:
        return
    for _, path in sorted(files)[:len(files) - DISK_ENTRIES + DISK_ENTRIES // 10]:
        try:
            os.unlink(path)
        except OSError:
            pass          # another worker pruned it first
