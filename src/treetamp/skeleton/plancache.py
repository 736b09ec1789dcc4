"""An exact cache of top-k planner answers: in memory for the process, and on disk.

Generated scenes of one family often pose the same symbolic problem (same box and table
names, same goal), and a bench worker solves many of them; K* is deterministic, so its answer
to the same input can be reused. The key is a SHA-256 over everything the answer depends on:
the full domain and problem text, k, the heuristic, the kstar-planner version and the size and
mtime of the planner files actually run (a rebuilt wheel misses). Errors and timeouts are never
stored.

Disk entries live under $XDG_CACHE_HOME/treetamp/kstar (default ~/.cache/treetamp/kstar), one
small JSON file per key, written atomically so that parallel workers may share it. A file is
never trusted as it stands: it carries its format, its own key and a SHA-256 of its payload's
exact text, and the caller's shape check (`parse`) runs on it; a file failing any of them is
a miss, and the answer planned instead overwrites it. So a cache can cost a planner call,
never change an answer. Temporary files of writes a kill interrupted are removed by a later
write (stale after TMP_STALE_S). The translator's output.sas is kept in memory for a few
texts, since the doubling loop asks K* the same question with a larger k.
TREETAMP_NO_CACHE=1 turns off all of it: memory, disk and output.sas reuse.
"""
from __future__ import annotations

import json
import os
import threading
import time
from collections import OrderedDict
from pathlib import Path
from typing import Any, Callable

try:
    from _sha256 import sha256       # hashlib's OpenSSL binding costs ~2 ms of a cold start
except ImportError:
    from hashlib import sha256

FORMAT = 2                   # bump when the stored layout or what the key covers changes
MEMORY_ENTRIES = 512
DISK_ENTRIES = 2000          # past this, a write drops the least recently written tenth
TRANSLATIONS = 8             # output.sas texts kept for the doubling loop's next call
TMP_PREFIX = ".tmp-"
TMP_STALE_S = 60.0           # a write takes milliseconds: an older temporary file is litter
_memory: OrderedDict[str, Any] = OrderedDict()        # key -> what get() returns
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


def checksum(payload_text: str) -> str:
    return sha256(payload_text.encode()).hexdigest()


def _head(key: str) -> str:
    return f'{{"format": {FORMAT}, "key": "{key}", "sha256": "'


def encode(key: str, entry: dict[str, Any]) -> str:
    """A disk entry: one JSON object whose header names the format, the key and the SHA-256
    of the payload's exact text, which follows it. The checksum covers the bytes as written,
    so reading needs no re-serialisation and any change to them is seen."""
    payload = json.dumps(entry, allow_nan=False)
    return f'{_head(key)}{checksum(payload)}", "entry": {payload}}}'


def decode(key: str, text: str) -> dict[str, Any] | None:
    """The payload of a disk entry written by `encode` for `key` and unchanged since, else None."""
    head = _head(key)
    cut = len(head) + 64
    mid = '", "entry": '
    if not (text.startswith(head) and text.startswith(mid, cut) and text.endswith("}")):
        return None
    payload = text[cut + len(mid):-1]
    if checksum(payload) != text[len(head):cut]:
        return None
    try:
        entry = json.loads(payload)
    except (ValueError, RecursionError):
        return None
    return entry if isinstance(entry, dict) else None


def get(key: str, parse: Callable[[dict[str, Any]], Any] | None = None) -> Any:
    """The stored answer for `key`, or None. A disk entry must be intact (`decode`) and pass
    `parse`, the caller's shape check and conversion: what it returns is what `get` returns
    and what memory keeps (a memory hit is never parsed again); its None, or an exception,
    makes the entry a miss. Without `parse`, the payload dict."""
    if not enabled():
        return None
    with _memory_lock:
        value = _memory.get(key)
        if value is not None:
            _memory.move_to_end(key)
            return value
    try:
        entry = decode(key, (cache_dir() / f"{key}.json").read_text())
    except (OSError, ValueError):
        return None
    if entry is None:
        return None
    try:
        value = entry if parse is None else parse(entry)
    except Exception:            # noqa: BLE001 - a shape check that trips is a failed check
        return None
    if value is not None:
        _remember(key, value)
    return value


def put(key: str, entry: dict[str, Any], value: Any = None) -> None:
    """Store `entry` (JSON-able) on disk; memory keeps `value`, what `get(key, parse)` would
    return for it (default: the entry itself)."""
    if not enabled():
        return
    _remember(key, entry if value is None else value)
    import tempfile       # only on a write: a cold hit need not import it

    directory = cache_dir()
    try:
        text = encode(key, entry)
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=TMP_PREFIX, suffix=".json")
    except (OSError, ValueError):
        return           # a read-only disk only costs the reuse, never the answer
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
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


def _remember(key: str, value: Any) -> None:
    with _memory_lock:
        _memory[key] = value
        _memory.move_to_end(key)
        while len(_memory) > MEMORY_ENTRIES:
            _memory.popitem(last=False)


def _prune(directory: Path) -> None:
    """Bound the disk cache and remove the temporary files of writes a kill cut short; runs
    on writes only, which follow a planner call anyway."""
    now = time.time()
    files = []
    try:
        for e in os.scandir(directory):
            if e.name.startswith(TMP_PREFIX):
                try:
                    if now - e.stat().st_mtime > TMP_STALE_S:
                        os.unlink(e.path)
                except OSError:
                    pass          # gone already, or another worker's to remove
            elif e.name.endswith(".json") and not e.name.startswith("."):
                try:
                    files.append((e.stat().st_mtime, e.path))
                except OSError:
                    pass          # another worker pruned it first
    except OSError:
        return
    if len(files) <= DISK_ENTRIES:
        return
    for _, path in sorted(files)[:len(files) - DISK_ENTRIES + DISK_ENTRIES // 10]:
        try:
            os.unlink(path)
        except OSError:
            pass          # another worker pruned it first
