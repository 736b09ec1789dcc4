"""The global generators (`random`, `numpy.random`) around solves.

A solve that runs alone seeds both from its seed and puts their states back afterwards, so a
stream drawing from them is reproducible. They are one per process, so this cannot hold for
solves that overlap (threads, or a solve inside a stream): a solve that starts while another
runs leaves them alone (the states are put back when the last of them ends), and while a
solve runs outside the main thread or beside another one the runner watches them around
each stream call (two state words of each, read through ctypes views: ~2 µs a watched call)
and warns once per solve when they moved. Thread-safe streams take `rng=True` and draw from
the numpy Generator they are given (made from the solve's seed).
"""
from __future__ import annotations

import ctypes
import random
import threading
import warnings
from typing import Any, Callable

import numpy as np

_lock = threading.Lock()
_running = 0                     # solves between __enter__ and __exit__, all threads
_saved: tuple | None = None      # the states before the first of overlapping solves seeded them


class GlobalRandomWarning(RuntimeWarning):
    """A stream drew from `random` / `numpy.random` while solves overlap."""


class GlobalGenerators:
    """One solve's hold on the global generators (a context manager)."""

    __slots__ = ("seed", "alone", "main", "warned", "_words")

    def __init__(self, seed: int | None) -> None:
        self.seed = seed
        self.alone = self.main = self.warned = False
        self._words: Callable[[], tuple] = fingerprint

    def __enter__(self) -> "GlobalGenerators":
        global _running, _saved
        self.main = threading.current_thread() is threading.main_thread()
        with _lock:
            self.alone = _running == 0
            _running += 1
            if self.alone and self.seed is not None:
                _saved = (random.getstate(), np.random.get_state())
                random.seed(self.seed)
                np.random.seed(self.seed % 2**32)
        self._words = _reader()
        return self

    def __exit__(self, *exc: Any) -> None:
        global _running, _saved
        with _lock:
            _running -= 1
            # Put back by the last of overlapping solves: the first one's end would hand
            # the others' streams a state that jumps back mid-solve.
            if _running == 0 and _saved is not None:
                random.setstate(_saved[0])
                np.random.set_state(_saved[1])
                _saved = None

    def watching(self) -> bool:
        """Whether stream calls are watched now: outside the main thread or beside another solve."""
        return not self.warned and (not self.main or _running > 1)

    def call(self, stream: str, call: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """`call(*args, **kwargs)`, warning if the global generators moved meanwhile."""
        before = self._words()
        try:
            return call(*args, **kwargs)
        finally:
            if not self.warned and self._words() != before:
                self.warned = True
                why = "outside the main thread" if not self.main else "beside another solve"
                warnings.warn(
                    f"the global random generator (random or numpy.random) moved during a call "
                    f"of stream {stream!r} in a solve running {why}: this stream, or one of a "
                    "solve running meanwhile, draws from it, and those draws are shared between "
                    "solves, so plans depend on timing. Give such streams rng=True and draw "
                    "from the numpy Generator they receive as rng= (docs/GUIDE.md)",
                    GlobalRandomWarning, stacklevel=2)


def fingerprint() -> tuple:
    """Words of the global generators' states that every draw changes."""
    return _reader()()


def _reader() -> Callable[[], tuple]:
    """`fingerprint` for the generators as they are now, with its memory views made once."""
    bg = _numpy_state()
    inst = random._inst            # the generator behind random.random(), random.seed()
    if type(bg) is np.random.MT19937:
        # struct mt19937_state { uint32_t key[624]; int pos; }: pos moves on every draw, the
        # key changes when the 624 words are regenerated.
        np_words = (ctypes.c_uint32 * 625).from_address(bg.ctypes.state_address)

        def numpy_words(bg=bg) -> tuple:          # bg: kept alive with its view
            return np_words[624], np_words[0]
    else:                         # another bit generator set as the global one: slow but exact
        def numpy_words() -> Any:
            return str(bg.state)
    if _FAST_RANDOM:
        r_words = (ctypes.c_uint32 * 2).from_address(id(inst) + _HEAD)

        def random_words(inst=inst) -> tuple:
            return r_words[0], r_words[1]
    else:
        random_words = inst.getstate

    def read() -> tuple:
        return numpy_words(), random_words()
    return read


def _numpy_state() -> Any:
    """The bit generator behind numpy.random.* (the legacy RandomState's MT19937), whose
    documented `ctypes.state_address` `_reader` reads."""
    get = getattr(np.random, "get_bit_generator", None)
    return get() if get is not None else np.random.mtrand._rand._bit_generator


# -- random: CPython's RandomObject { PyObject_HEAD; int index; uint32_t state[624]; } ----
_HEAD = object.__basicsize__


def _struct_words(r: random.Random) -> tuple[int, int]:
    words = (ctypes.c_uint32 * 2).from_address(id(r) + _HEAD)
    return words[0], words[1]


def _struct_layout_holds() -> bool:
    """Whether `_struct_words` reads (index, state[0]) on this interpreter: checked once."""
    try:
        r = random.Random(12345)
        r.getrandbits(32)
        index, first = _struct_words(r)
        return index == 1 and first == r.getstate()[1][0]
    except Exception:  # noqa: BLE001 - any surprise: use the slow, exact path
        return False


_FAST_RANDOM = _struct_layout_holds()
