"""A stream's answer as the runner's Outcome: declared outputs checked (OutputArity), a list
function's items, a generator's draw copied as it was yielded, failures with their
culprits, and the reason of an exception out of user code. A mixin of StreamMapRunner: it
reads the runner's problem (`p`) and table."""
from __future__ import annotations

import copy

from treetamp.engine.budget import StreamTimeout
from treetamp.engine.kinds import Failed, OutputArity, as_outputs
from treetamp.search.interfaces import Failure, Outcome
from treetamp.skeleton.types import StreamStep


class StreamAnswers:
    def _items(self, step: StreamStep, raw: list) -> list[tuple]:
        """A list function's items as output tuples (OutputArity names the first bad one)."""
        items = []
        for i, o in enumerate(raw):
            try:
                items.append(as_outputs(o, len(step.outputs)))
            except OutputArity as exc:
                raise _ArityError(f"item {i} of the list: " + self._arity(step, exc)) from None
            if items[-1] is None:
                raise _ArityError(f"item {i} of the list is None: {self._arity_hint(step)}")
        return items

    def _arity(self, step: StreamStep, exc: OutputArity) -> str:
        return exc.message(step.stream, self.p.streams.stream(step.stream).outputs)

    def _arity_hint(self, step: StreamStep) -> str:
        outs = self.p.streams.stream(step.stream).outputs
        return f"stream {step.stream!r} lists output tuples of {len(outs)} ({' '.join(outs)})"

    def _snapshot(self, item):
        """A generator's draw with its new unhashable values copied as they are now.

        Unhashable values are objects by identity, and a generator may yield the same
        container again and again, changed in place between yields (PDDLStream's rmmp:
        `mode2[block] = ...; yield (mode2,)` in a loop). Kept as it is, every draw is the
        same object, so every call downstream hits the first draw's memo and the generator
        gives one value however often it is drawn; and the values already drawn change under
        the results computed from them. A shallow copy at the draw keeps each draw the value
        it was when yielded. Values the problem already knows (initial objects, other steps'
        outputs) keep their identity: the copy is only of what is new."""
        if isinstance(item, tuple):
            return tuple(self._fresh_copy(x) for x in item)
        return self._fresh_copy(item)

    def _fresh_copy(self, value):
        if value is None or isinstance(value, Failed):
            return value
        try:
            hash(value)
            return value
        except TypeError:
            pass
        if self.table.known(value) is not None:
            return value
        try:
            return copy.copy(value)
        except Exception:  # noqa: BLE001 - an object that cannot be copied keeps its identity
            return value

    def _bound(self, step: StreamStep, answer, values, deterministic: bool = False) -> Outcome:
        """A stream's answer (checked against its declared outputs) as an Outcome."""
        try:
            outs = as_outputs(answer, len(step.outputs))
        except OutputArity as exc:
            return self._fail(step, values, "arity", self._arity(step, exc), deterministic)
        if outs is None:
            return self._fail(step, values, "none", "", deterministic)
        if len(outs) == 1 and isinstance(outs[0], Failed):
            return self._fail(step, values, outs[0].reason, outs[0].detail, deterministic,
                              outs[0].culprits)
        return Outcome(True, dict(zip(step.outputs, outs)), deterministic=deterministic)

    def _fail(self, step, values, reason: str, detail: str, deterministic: bool = True,
              culprits: tuple[str, ...] = ()) -> Outcome:
        return Outcome(False, failure=Failure(step.name, reason, tuple(step.inputs), detail,
                                              tuple(culprits)), deterministic=deterministic)


class _ArityError(Exception):
    """A list function's list with an item that is not an output tuple."""


def why(exc: Exception) -> tuple[str, str]:
    """(reason, detail) of an exception out of user code."""
    if isinstance(exc, StreamTimeout):
        return "timeout", str(exc)
    if isinstance(exc, _ArityError):
        return "arity", str(exc)
    return "error", f"{type(exc).__name__}: {exc}"
