"""A solve's time budget, kept even by stream calls that never return on their own.

`Budget(time_limit)` is entered for a solve; the runner makes every call of user code
(streams, a generator's `next`, list maps, costs, world updates) through `Budget.call`.
A call that starts after the deadline is not made; one still running at the deadline is
interrupted in the main thread: a SIGALRM timer, armed once per budget (not per call:
`setitimer` arm + disarm costs ~1 µs, the guard ~0.3 µs a call), runs a handler that raises
a private BaseException inside the call, so the stream's own `except Exception` does not
swallow it; `call` turns it into `StreamTimeout`, that stream's failure. The handler
re-fires every 50 ms while an expired budget is still inside a call (a stream that
swallowed it).

Nest-safe: budgets entered inside a guarded call (a solve inside a stream) stack; the
alarm is armed for the earliest deadline, and a timer someone else armed before
(pytest-timeout, a user's alarm) is kept: its handler is called when its time comes and it
is re-armed, with its original handler, when the last budget exits. What cannot be interrupted: a long C
call (inside PyBullet, numpy, a C extension) holds the handler until it returns; and in
threads other than the main one nothing is interrupted, the deadline is checked before each
call only.
"""
from __future__ import annotations

import math
import numbers
import os
import signal
import threading
import time
from typing import Any, Callable

from treetamp.errors import InputError

_REPEAT_S = 0.05                # how soon the alarm fires again for a call that ignored it
_LONGEST_S = 1e6                # setitimer overflows time_t past ~1e11 s; an early alarm re-arms
_HAS_TIMER = hasattr(signal, "setitimer") and hasattr(signal, "SIGALRM")


class StreamTimeout(Exception):
    """A guarded call the budget ended: interrupted, or not started after the deadline."""

    def __init__(self, message: str, interrupted: bool) -> None:
        super().__init__(message)
        self.interrupted = interrupted


class Overrun(BaseException):
    """Raised by the alarm inside a call of `budget`; never leaves the guarded call's caller."""

    def __init__(self, budget: "Budget") -> None:
        super().__init__("time limit reached")
        self.budget = budget


class SolveArgumentError(InputError, ValueError):
    """A solve argument out of range: an InputError (exit 2 on the command line) that
    Python callers may also catch as ValueError."""


def check_limits(time_limit: Any, k: Any, seed: Any = None, **more_counts: Any) -> None:
    """Reject limits that would make a solve loop forever or fail late, naming the argument.

    `more_counts` are further integer arguments that must be >= 1 (max_k=..., max_levels=...)."""
    if isinstance(time_limit, bool) or not isinstance(time_limit, numbers.Real):
        raise SolveArgumentError(f"time_limit must be a number of seconds, got {time_limit!r}", "<solve>")
    if not math.isfinite(time_limit) or time_limit <= 0:
        raise SolveArgumentError(f"time_limit must be a finite number of seconds > 0, got {time_limit!r}",
                                 "<solve>")
    for name, value in (("k", k),) + tuple(more_counts.items()):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
            raise SolveArgumentError(f"{name} must be an integer >= 1, got {value!r}", "<solve>")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0):
        raise SolveArgumentError(f"seed must be None or an integer >= 0, got {seed!r}", "<solve>")


class Budget:
    """The deadline of one solve; `time_limit=None`: none (calls are still made through it)."""

    __slots__ = ("time_limit", "deadline", "expired", "in_call", "clock", "_timed", "_poll")

    def __init__(self, time_limit: float | None = None, start: float | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.time_limit = time_limit
        t0 = clock() if start is None else start
        self.deadline = math.inf if time_limit is None else t0 + time_limit
        self.expired = False
        self.in_call = 0            # guarded calls of this budget now running (main thread)
        self._timed = False         # registered with the alarm
        # Read the clock before each call: only without the alarm (another thread), which
        # would otherwise set `expired` itself.
        self._poll = self.deadline < math.inf

    def left(self) -> float:
        return self.deadline - self.clock()

    def call(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """`fn(*args, **kwargs)`, or StreamTimeout when the budget ends it. (The runner's hot
        path, StreamMapRunner._call, is this same code inline: one frame less per stream.)"""
        self.refuse_if_over()
        try:
            # in_call > 0 only between these two lines, so wherever the alarm raises for
            # this budget (inside fn, or in this frame around a C fn such as time.sleep)
            # the except below catches it; no bytecode between them lets a handler run.
            self.in_call += 1
            try:
                return fn(*args, **kwargs)
            finally:
                self.in_call -= 1
        except Overrun as exc:
            raise self.interrupted(exc) from None

    def refuse_if_over(self) -> None:
        """StreamTimeout (the call is not made) once the deadline has passed."""
        if self.expired or (self._poll and self.clock() >= self.deadline):
            self.expired = True
            raise StreamTimeout(f"not called: the time limit ({self.time_limit:g} s) had passed", False)

    def interrupted(self, exc: "Overrun") -> StreamTimeout:
        """The StreamTimeout for an alarm that interrupted a call; an outer budget's alarm
        is raised on, to unwind to the call it belongs to."""
        if exc.budget is not self:
            raise exc
        over = self.clock() - self.deadline
        return StreamTimeout(f"interrupted at the time limit ({self.time_limit:g} s; "
                             f"{over:.2f} s past it)", True)

    # -- the alarm (main thread only) -----------------------------------------------------
    def __enter__(self) -> "Budget":
        if (_HAS_TIMER and self.deadline < math.inf
                and threading.current_thread() is threading.main_thread()):
            with _Masked():
                if _Alarm.enter():
                    _Alarm.stack.append(self)
                    self._timed, self._poll = True, False
                    _Alarm.arm()
        return self

    def __exit__(self, *exc: Any) -> None:
        if not self._timed:
            return
        with _Masked():
            self._timed, self._poll = False, True
            _Alarm.stack[:] = [b for b in _Alarm.stack if b is not self]
            if _Alarm.stack:
                _Alarm.arm()
            else:
                _Alarm.leave()


class _Alarm:
    """The process's SIGALRM while budgets are entered: their stack and what was there before."""

    stack: list[Budget] = []
    prev_handler: Any = None
    prev_due: float | None = None     # when the timer armed before us was to fire
    prev_interval: float = 0.0

    @classmethod
    def enter(cls) -> bool:
        """Install the handler for the first budget; False when SIGALRM is not ours to take."""
        if cls.stack:
            return True
        current = signal.getsignal(signal.SIGALRM)
        if current is None:           # a handler installed from C: it cannot be put back
            return False
        delay, interval = signal.setitimer(signal.ITIMER_REAL, 0)
        cls.prev_handler = signal.signal(signal.SIGALRM, _on_alarm)
        cls.prev_due = time.monotonic() + delay if delay > 0 else None
        cls.prev_interval = interval
        return True

    @classmethod
    def leave(cls) -> None:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, cls.prev_handler)
        if cls.prev_due is not None:
            signal.setitimer(signal.ITIMER_REAL, max(cls.prev_due - time.monotonic(), 1e-6),
                             cls.prev_interval)
        cls.prev_handler, cls.prev_due, cls.prev_interval = None, None, 0.0

    @classmethod
    def arm(cls) -> None:
        """Fire at the next deadline, the earlier timer's time, or soon for an ignored alarm."""
        now = time.monotonic()
        due = math.inf
        for b in cls.stack:
            if b.expired:
                if b.in_call:
                    due = min(due, now + _REPEAT_S)
            else:
                due = min(due, now + max(b.left(), 0.0))
        if cls.prev_due is not None:
            due = min(due, cls.prev_due)
        signal.setitimer(signal.ITIMER_REAL,
                         min(max(due - now, 1e-4), _LONGEST_S) if due < math.inf else 0)


def _on_alarm(signum: int, frame: Any) -> None:
    for b in _Alarm.stack:
        if not b.expired and b.left() <= 0:
            b.expired = True
    now = time.monotonic()
    if _Alarm.prev_due is not None and now >= _Alarm.prev_due:
        handler = _Alarm.prev_handler
        _Alarm.prev_due = now + _Alarm.prev_interval if _Alarm.prev_interval > 0 else None
        _Alarm.arm()
        _deliver(handler, signum, frame)
    else:
        _Alarm.arm()
    for b in _Alarm.stack:             # the outermost overrun first: it unwinds the inner ones
        if b.expired and b.in_call:
            raise Overrun(b)


def _deliver(handler: Any, signum: int, frame: Any) -> None:
    """The earlier timer's signal, as it would have arrived without us."""
    if callable(handler):
        handler(signum, frame)
    elif handler == signal.SIG_DFL:   # SIGALRM's default action ends the process
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGALRM)


class _Masked:
    """SIGALRM held back while the stack and the timer change (delivered right after)."""

    def __enter__(self) -> None:
        self.old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})

    def __exit__(self, *exc: Any) -> None:
        signal.pthread_sigmask(signal.SIG_SETMASK, self.old)
