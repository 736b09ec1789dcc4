"""S-expression reader that remembers where every token came from, for precise error messages."""
from __future__ import annotations

import re

from treetamp.errors import InputError

_TOKEN = re.compile(r"\s+|;[^\n]*|\(|\)|[^\s();]+")


class Sym(str):
    """A symbol (lower-cased, as PDDL is case-insensitive) with its source position."""

    line: int
    column: int

    def __new__(cls, text: str, line: int = 0, column: int = 0) -> "Sym":
        s = super().__new__(cls, text.lower())
        s.line, s.column = line, column
        return s


class SList(list):
    """A parenthesised list with the position of its opening parenthesis."""

    def __init__(self, items=(), line: int = 0, column: int = 0):
        super().__init__(items)
        self.line, self.column = line, column


def parse_sexpr(text: str, file: str = "<input>") -> SList:
    """Read one top-level s-expression; anything after it (other than comments) is an error."""
    stack: list[SList] = []
    top: SList | None = None
    line, line_start = 1, 0
    for m in _TOKEN.finditer(text):
        tok = m.group()
        col = m.start() - line_start + 1
        if tok[0].isspace() or tok[0] == ";":
            nl = tok.count("\n")
            if nl:
                line += nl
                line_start = m.start() + tok.rindex("\n") + 1
            continue
        if top is not None and tok == ")":
            raise InputError("unbalanced parenthesis: ')' without a matching '('", file, line, col)
        if top is not None:
            raise InputError("unexpected text after the closing parenthesis of the definition",
                             file, line, col)
        if tok == "(":
            stack.append(SList(line=line, column=col))
        elif tok == ")":
            if not stack:
                raise InputError("unbalanced parenthesis: ')' without a matching '('", file, line, col)
            done = stack.pop()
            if stack:
                stack[-1].append(done)
            else:
                top = done
        else:
            if not stack:
                raise InputError(f"expected '(' but found {tok!r}", file, line, col)
            stack[-1].append(Sym(tok, line, col))
    if stack:
        open_ = stack[-1]
        raise InputError("unbalanced parenthesis: '(' opened here is never closed",
                         file, open_.line, open_.column)
    if top is None:
        raise InputError("empty file: expected '(define ...)'", file, 1, 1)
    return top


def position(node, fallback: SList | None = None) -> tuple[int, int]:
    """Line and column of a token or list; `fallback` when the node carries none."""
    for n in (node, fallback):
        if n is not None and getattr(n, "line", 0):
            return n.line, n.column
    return 0, 0
