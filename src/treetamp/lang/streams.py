"""Read PDDLStream's `stream.pddl` unchanged: `:stream`, `:function`, `:predicate`, `:rule`.

Variables must be in scope and each predicate keeps one arity; given the domain, its
declared predicates are held to their declared arity.
"""
from __future__ import annotations

from pathlib import Path

from treetamp.lang.ast import Atom, Domain, FuncTerm, Rule, Stream, StreamFile, StreamFunction, StreamPredicate
from treetamp.lang.reader import Reader, keyword_args, sections
from treetamp.lang.sexpr import SList, parse_sexpr

STREAM_SECTIONS = (":stream", ":function", ":predicate", ":rule")
STREAM_KEYS = (":inputs", ":domain", ":outputs", ":certified", ":fluents")
RULE_KEYS = (":inputs", ":domain", ":certified")


class _LooseReader(Reader):
    """Without a domain: learn each predicate's arity from its first use and hold it to that."""

    def atom(self, node: SList, scope: set[str]) -> Atom:
        if node and not isinstance(node[0], SList) and node[0] != "=" and node[0] not in self.predicates:
            self.predicates[str(node[0])] = tuple(range(len(node) - 1))  # arity only
        return super().atom(node, scope)


def parse_streams(text: str, file: str = "<stream>", domain: Domain | None = None) -> StreamFile:
    # Stream-only predicates (Pose, Traj, ...) need no declaration in the domain, as in
    # PDDLStream; predicates the domain does declare must keep their arity.
    reader = _LooseReader(file, check_constants=False)
    if domain is not None:
        reader.predicates.update(domain.predicates)
        reader.functions.update(domain.functions)
    node = parse_sexpr(text, file)
    if not node or node[0] != "define" or len(node) < 2 or not isinstance(node[1], SList) \
            or len(node[1]) != 2 or node[1][0] != "stream":
        raise reader.error("expected '(define (stream NAME) ...)'", node[1] if len(node) > 1 else node, node)
    name = str(node[1][1])
    streams, functions, predicates, rules = [], [], [], []
    for sec in sections(node, reader, STREAM_SECTIONS, "a stream file"):
        key = sec[0]
        if key == ":stream":
            streams.append(_stream(sec, reader))
        elif key == ":rule":
            rules.append(_rule(sec, reader))
        else:
            head, dom = _head_and_domain(sec, reader)
            if key == ":function":
                functions.append(_function(head, reader, dom, domain))
            else:
                predicates.append(StreamPredicate(reader.atom(head, {str(a) for a in head[1:]}), dom))
    names = [s.name for s in streams]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise reader.error(f"stream {sorted(dup)[0]!r} is defined twice", node)
    return StreamFile(name, tuple(streams), tuple(functions), tuple(predicates), tuple(rules), file,
                      tuple(reader.warnings))


def _head_and_domain(sec: SList, reader: Reader) -> tuple[SList, tuple[Atom, ...]]:
    """`(:function HEAD DOMAIN)` or `(:predicate HEAD DOMAIN)`. PDDLStream also takes them
    without DOMAIN (`(:function (MoveCost))`): read as the empty conjunction, with a warning."""
    key = sec[0]
    shape = f"'({key} (HEAD ?args) (and ...))'"
    if len(sec) < 2:
        raise reader.error(f"expected {shape}; found nothing after {key}", sec)
    if len(sec) > 3:
        raise reader.error(f"expected {shape}; found {len(sec) - 3} more item(s) after the domain",
                           sec[3], sec)
    head = reader.slist(sec[1], "the head, such as (Dist ?q1 ?q2)", sec)
    if not head:
        raise reader.error(f"expected a {key[1:]} name in the head, found '()'", head, sec)
    reader.symbol(head[0], f"a {key[1:]} name", head)
    scope = {p.name for p in reader.typed_list(head[1:], True, head)}
    if len(sec) == 2:
        reader.warn(f"{key} {head[0]!r} has no domain facts; read as '(and)' (no condition)", sec)
        return head, ()
    return head, _conjunction(sec[2], reader, scope, ":domain")


def _function(head: SList, reader: Reader, dom: tuple[Atom, ...], domain: Domain | None
              ) -> StreamFunction:
    """A function declared by the domain (or earlier here) must keep its arity."""
    name, params = str(head[0]), reader.typed_list(head[1:], True, head)
    if name in reader.functions and len(reader.functions[name]) != len(params):
        where = "the domain" if domain is not None and name in domain.functions else "this file"
        raise reader.error(f"function {name!r} takes {len(reader.functions[name])} argument(s) in "
                           f"{where}, found {len(params)}", head[0], head)
    reader.functions.setdefault(name, params)
    return StreamFunction(FuncTerm(name, tuple(p.name for p in params)), dom)


def _variables(node, reader: Reader, what: str, parent: SList) -> tuple[str, ...]:
    node = reader.slist(node, f"the {what} list", parent)
    return tuple(p.name for p in reader.typed_list(node, True, node))


def _conjunction(node, reader: Reader, scope: set[str], what: str) -> tuple[Atom, ...]:
    """Stream domains and certified facts are conjunctions of atoms, as in PDDLStream."""
    node = reader.slist(node, f"the {what} facts", None)
    if not node:
        return ()
    parts = node[1:] if node[0] == "and" else [node]
    out = []
    for part in parts:
        part = reader.slist(part, f"an atom in {what}", node)
        if part and part[0] in ("not", "or", "exists", "forall", "imply", "when"):
            raise reader.error(f"{what} must be a conjunction of atoms; found {part[0]!r}", part[0], part)
        out.append(reader.atom(part, scope))
    return tuple(out)


def _stream(sec: SList, reader: Reader) -> Stream:
    if len(sec) < 2:
        raise reader.error("expected a stream name after :stream", sec)
    name = reader.symbol(sec[1], "a stream name", sec)
    kw = keyword_args(sec, reader, STREAM_KEYS)
    inputs = _variables(kw.get(":inputs", SList()), reader, ":inputs", sec)
    outputs = _variables(kw.get(":outputs", SList()), reader, ":outputs", sec)
    if set(inputs) & set(outputs):
        raise reader.error(f"stream {name!r}: a variable is both input and output", sec)
    domain = _conjunction(kw.get(":domain", SList()), reader, set(inputs), ":domain")
    certified = _conjunction(kw.get(":certified", SList()), reader, set(inputs) | set(outputs), ":certified")
    fluents_node = reader.slist(kw.get(":fluents", SList()), "the :fluents list", sec)
    fluents = tuple(str(reader.symbol(f, "a predicate name", fluents_node)) for f in fluents_node)
    return Stream(str(name), inputs, domain, outputs, certified, fluents)


def _rule(sec: SList, reader: Reader) -> Rule:
    kw = keyword_args(sec, reader, RULE_KEYS, start=1)
    inputs = _variables(kw.get(":inputs", SList()), reader, ":inputs", sec)
    domain = _conjunction(kw.get(":domain", SList()), reader, set(inputs), ":domain")
    certified = _conjunction(kw.get(":certified", SList()), reader, set(inputs), ":certified")
    return Rule(inputs, domain, certified)


def load_streams(path: str | Path, domain: Domain | None = None) -> StreamFile:
    return parse_streams(Path(path).read_text(), str(path), domain)
