"""A PDDLProblem as the engine's Problem (`to_engine`): PDDLStream's features treetamp lacks
refused up front, several stream files merged, stream-map names no file defines left out,
and a WildOutput's facts collected for the next round of skeletons."""
from __future__ import annotations

import contextvars
from dataclasses import replace
from typing import Any, Callable, Iterable

from treetamp.engine import kinds
from treetamp.engine.problem import make_problem
from treetamp.errors import InputError
from treetamp.lang.reader import NotSupported
from treetamp.pddlstream.language import PDDLProblem, WildOutput

__all__ = ["to_engine"]


# -- problems -------------------------------------------------------------------------------
def _texts(stream_pddl) -> list[str]:
    if stream_pddl is None:
        return []
    if isinstance(stream_pddl, str):
        return [stream_pddl]
    return list(stream_pddl)


def _refuse(problem: PDDLProblem) -> None:
    if ":durative-action" in problem.domain_pddl.lower():
        raise NotSupported("temporal domains (:durative-action) are not supported by treetamp",
                           "<domain>")
    for text in _texts(problem.stream_pddl):
        if "(:optimizer" in text.lower():
            raise NotSupported("optimizer streams ((:optimizer ...)) are not supported by treetamp",
                               "<stream>")
    if isinstance(problem.stream_map, str):
        raise NotSupported(f"stream_map={problem.stream_map!r} (PDDLStream's debug modes) is not "
                           "supported: give a dict from stream names to callables", "<stream map>")


def to_engine(problem: PDDLProblem, extra_init: Iterable[tuple] = ()):
    """The engine's Problem of a PDDLProblem (with `extra_init` facts: a WildOutput's)."""
    from treetamp.lang.pddl import parse_domain

    _refuse(problem)
    domain = parse_domain(problem.domain_pddl, "<domain>")
    streams = _merge(_texts(problem.stream_pddl), domain)
    stream_map, unused = _defined_only(problem.stream_map, streams)
    engine = make_problem(domain, streams, list(problem.init) + list(extra_init), problem.goal,
                          _wild_aware(stream_map, streams), problem.constant_map, lax_init=True)
    if unused:
        engine.warnings.append("<stream map>: warning: no stream, predicate or function of the "
                               "stream file is named " + ", ".join(map(repr, unused))
                               + "; left out, as PDDLStream does")
    return engine


def _defined_only(stream_map, streams) -> tuple[Any, list[str]]:
    """PDDLStream ignores stream-map names its stream files do not define (its examples keep
    entries for optional files); the engine refuses them, so they are left out here."""
    if not isinstance(stream_map, dict):
        return stream_map, []
    known = set()
    if streams is not None:
        known = ({s.name for s in streams.streams} | {p.head.predicate for p in streams.predicates}
                 | {f.head.name for f in streams.functions})
    unused = [str(k) for k in stream_map if str(k).lower() not in known]
    return {k: v for k, v in stream_map.items() if str(k) not in unused}, unused


def _merge(texts: list[str], domain):
    """Several stream files as one StreamFile (PDDLStream takes a list); each keeps its own
    name in error messages."""
    from treetamp.lang.ast import StreamFile
    from treetamp.lang.streams import parse_streams

    files = [parse_streams(t, f"<stream {i}>" if len(texts) > 1 else "<stream>", domain)
             for i, t in enumerate(texts)]
    if not files:
        return None
    if len(files) == 1:
        return files[0]
    names = [st.name for f in files for st in f.streams]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"stream {dup[0]!r} is defined in two stream files", "<stream>")
    merged = StreamFile("merged", tuple(st for f in files for st in f.streams),
                        tuple(x for f in files for x in f.functions),
                        tuple(x for f in files for x in f.predicates),
                        tuple(x for f in files for x in f.rules), "<streams>")
    return replace(merged, warnings=tuple(w for f in files for w in f.warnings))


# -- WildOutput: facts a stream certifies besides its outputs ---------------------------------
WILD_SINK: contextvars.ContextVar = contextvars.ContextVar("treetamp_wild_facts", default=None)


class WildFacts:
    """The facts WildOutputs brought during one solve, each once (by content)."""

    def __init__(self) -> None:
        self.facts: list[tuple] = []
        self._keys: set = set()
        self.fresh = False              # facts arrived that the skeletons have not seen
        self.refused = ""               # what a stream asked for that treetamp does not do

    def add(self, output: WildOutput) -> None:
        if output.actions:
            # Raised by solve, not here: inside a stream call it would be that call's failure.
            self.refused = ("WildOutput(actions=...) is not supported: streams may certify facts, "
                            "not add actions")
            self.fresh = True           # stops the search
            return
        for f in output.facts:
            key = tuple(_content_key(x) for x in f)
            if key not in self._keys:
                self._keys.add(key)
                self.facts.append(tuple(f))
                self.fresh = True


def _content_key(value):
    try:
        hash(value)
        return value
    except TypeError:
        pass
    tobytes = getattr(value, "tobytes", None)
    if tobytes is not None:        # numpy arrays: the same pose computed again is the same fact
        return ("array", str(getattr(value, "dtype", "")), getattr(value, "shape", None), tobytes())
    if isinstance(value, (list, tuple)):
        return ("seq",) + tuple(_content_key(x) for x in value)
    return ("id", id(value))


def _unwild(value):
    """A stream's answer with a WildOutput's facts taken out: its values as the answer."""
    if isinstance(value, WildOutput):
        sink = WILD_SINK.get()
        if sink is not None:
            sink.add(value)
        return list(value.values)
    return value


def _wild_aware(stream_map, streams) -> dict:
    """The stream map with every stream's callable unpacking WildOutputs (PDDLStream's raw
    stream-map entries are generators of output lists, which the engine takes as they are)."""
    if not isinstance(stream_map, dict) or streams is None:
        return stream_map
    out = dict(stream_map)
    lower = {str(k).lower(): k for k in stream_map}
    for s in streams.streams:
        key = lower.get(s.name)
        if key is None:
            continue
        try:
            kind = kinds.as_kind(stream_map[key], bool(s.outputs))
        except TypeError:
            continue                 # make_problem names the bad entry
        out[key] = replace(kind, fn=_unwild_fn(kind))
    return out


def _unwild_fn(kind) -> Callable:
    fn = kind.fn
    if isinstance(kind, kinds.Generator):
        def gen(*args, **kwargs):
            for item in fn(*args, **kwargs):
                yield _unwild(item)
        return gen
    if isinstance(kind, (kinds.Function, kinds.Sampler)):
        def one(*args, **kwargs):
            # a function has one answer: a WildOutput's first values tuple, None without one
            raw = fn(*args, **kwargs)
            if isinstance(raw, WildOutput):
                values = _unwild(raw)
                return values[0] if values else None
            return raw
        return one
    return lambda *args, **kwargs: _unwild(fn(*args, **kwargs))
