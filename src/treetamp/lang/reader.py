"""Shared pieces of the PDDL readers: typed lists, formulas and effects, checked as they are read.

Each reader holds the file name and the declarations in scope, so every error can say
exactly where it is and what was expected.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from treetamp.errors import InputError
from treetamp.lang.ast import (TRUE, And, Atom, Effect, Exists, Forall, ForallEffect, Formula,
                               FuncTerm, Imply, Increase, Literal, Not, Or, Param, When)
from treetamp.lang.sexpr import SList, Sym, position


class NotSupported(InputError):
    """A feature of PDDL or PDDLStream that treetamp does not plan with; the message names it.
    Raised before any planning (treetamp.pddlstream re-exports it)."""


@dataclass
class Reader:
    file: str
    predicates: dict[str, tuple[Param, ...]] = field(default_factory=dict)
    functions: dict[str, tuple[Param, ...]] = field(default_factory=dict)
    constants: set[str] = field(default_factory=set)
    check_constants: bool = True
    warnings: list[str] = field(default_factory=list)
    # Lax like PDDLStream (its domains use cost functions they never declare): an undeclared
    # function is declared by its first use, with that arity, and warned about.
    declare_functions: bool = False
    implicit_functions: dict[str, tuple[int, int]] = field(default_factory=dict)  # -> first use

    # -- errors -------------------------------------------------------------------------
    def error(self, message: str, node=None, parent: SList | None = None) -> InputError:
        line, col = position(node, parent)
        return InputError(message, self.file, line, col)

    def warn(self, message: str, node=None) -> None:
        line, col = position(node)
        self.warnings.append(f"{self.file}:{line}:{col}: warning: {message}")

    def symbol(self, node, what: str, parent: SList | None = None) -> Sym:
        if not isinstance(node, Sym):
            raise self.error(f"expected {what}, found a parenthesised list", node, parent)
        return node

    def slist(self, node, what: str, parent: SList | None = None) -> SList:
        if not isinstance(node, SList):
            raise self.error(f"expected {what} in parentheses, found {node!r}", node, parent)
        return node

    # -- typed lists ----------------------------------------------------------------------
    def typed_list(self, items: SList | list, variables: bool, parent: SList | None = None
                   ) -> tuple[Param, ...]:
        """`?a ?b - t ?c` (or names without `?`); untyped entries are of type `object`."""
        out: list[Param] = []
        pending: list[Sym] = []
        i = 0
        while i < len(items):
            tok = items[i]
            if isinstance(tok, SList):
                raise self.error("expected a name or '-' in a typed list, found a list", tok, parent)
            if tok == "-":
                if i + 1 >= len(items) or not pending:
                    raise self.error("expected a type name after '-'", tok, parent)
                t = items[i + 1]
                if isinstance(t, SList):
                    raise self.error("'(either ...)' types are not supported; declare a common "
                                     "supertype", t, parent)
                out.extend(Param(p, str(t)) for p in pending)
                pending = []
                i += 2
                continue
            if variables and not tok.startswith("?"):
                raise self.error(f"expected a variable (starting with '?'), found {tok!r}", tok, parent)
            pending.append(tok)
            i += 1
        out.extend(Param(p) for p in pending)
        return tuple(out)

    # -- formulas ---------------------------------------------------------------------------
    def term(self, tok, scope: set[str], parent: SList) -> str:
        tok = self.symbol(tok, "a variable or an object name", parent)
        if tok.startswith("?"):
            if tok not in scope:
                raise self.error(f"undeclared variable {tok!r}; expected one of the parameters "
                                 f"({', '.join(sorted(scope)) or 'none'})", tok, parent)
        elif self.check_constants and tok not in self.constants:
            raise self.error(f"undeclared object or constant {tok!r}", tok, parent)
        return str(tok)

    def atom(self, node: SList, scope: set[str]) -> Atom:
        if not node:
            raise self.error("expected a predicate name, found '()'", node)
        pred = self.symbol(node[0], "a predicate name", node)
        args = tuple(self.term(a, scope, node) for a in node[1:])
        if pred == "=":
            if len(args) != 2:
                raise self.error(f"'=' takes 2 arguments, found {len(args)}", pred, node)
            return Atom("=", args)
        if pred not in self.predicates:
            raise self.error(f"undeclared predicate {pred!r}; declare it in (:predicates ...)", pred, node)
        want = len(self.predicates[pred])
        if want != len(args):
            raise self.error(f"predicate {pred!r} takes {want} argument(s), found {len(args)}", pred, node)
        return Atom(str(pred), args)

    def formula(self, node, scope: set[str]) -> Formula:
        node = self.slist(node, "a formula")
        if not node:
            return TRUE
        head = node[0]
        if isinstance(head, SList):
            raise self.error("expected a connective or predicate name, found a list", head, node)
        if head == "and":
            return And(tuple(self.formula(p, scope) for p in node[1:]))
        if head == "or":
            return Or(tuple(self.formula(p, scope) for p in node[1:]))
        if head == "not":
            self.arity(node, 1)
            return Not(self.formula(node[1], scope))
        if head == "imply":
            self.arity(node, 2)
            return Imply(self.formula(node[1], scope), self.formula(node[2], scope))
        if head in ("exists", "forall"):
            self.arity(node, 2)
            params = self.typed_list(self.slist(node[1], "quantified variables", node), True, node)
            body = self.formula(node[2], scope | {p.name for p in params})
            return (Exists if head == "exists" else Forall)(params, body)
        return self.atom(node, scope)

    def arity(self, node: SList, n: int) -> None:
        if len(node) - 1 != n:
            raise self.error(f"{node[0]!r} takes {n} argument(s), found {len(node) - 1}", node)

    # -- effects ------------------------------------------------------------------------
    def effects(self, node, scope: set[str]) -> tuple[Effect, ...]:
        node = self.slist(node, "an effect")
        if not node:
            return ()
        head = node[0]
        if head == "and":
            return tuple(e for part in node[1:] for e in self.effects(part, scope))
        if head == "not":
            self.arity(node, 1)
            inner = self.slist(node[1], "an atom", node)
            return (Literal(self.atom(inner, scope), positive=False),)
        if head == "when":
            self.arity(node, 2)
            return (When(self.formula(node[1], scope), self.effects(node[2], scope)),)
        if head == "forall":
            self.arity(node, 2)
            params = self.typed_list(self.slist(node[1], "quantified variables", node), True, node)
            return (ForallEffect(params, self.effects(node[2], scope | {p.name for p in params})),)
        if head in ("increase", "decrease", "assign", "scale-up", "scale-down"):
            if head != "increase":
                raise self.error(f"numeric effect {head!r} is not supported; only "
                                 "(increase (total-cost) ...) is", head, node)
            self.arity(node, 2)
            return (Increase(self.func_term(node[1], scope), self.amount(node[2], scope)),)
        return (Literal(self.atom(node, scope)),)

    def func_term(self, node, scope: set[str]) -> FuncTerm:
        node = self.slist(node, "a function term such as (total-cost)")
        name = self.symbol(node[0], "a function name", node) if node else None
        if name is None:
            raise self.error("expected a function name, found '()'", node)
        args = tuple(self.term(a, scope, node) for a in node[1:])
        if name == "total-cost" and name not in self.functions:
            self.functions["total-cost"] = ()
        if name not in self.functions:
            if not self.declare_functions:
                raise self.error(f"undeclared function {name!r}; declare it in (:functions ...)", name, node)
            if name in self.predicates:
                raise self.error(f"{name!r} is a predicate, not a function; declare the function "
                                 "in (:functions ...)", name, node)
            self.functions[str(name)] = tuple(Param(f"?x{i}") for i in range(len(args)))
            self.implicit_functions[str(name)] = position(name)
            self.warn(f"function {name!r} is not declared in (:functions ...); declared with "
                      f"{len(args)} argument(s), as used here", name)
        want = len(self.functions[name])
        if want != len(args):
            first = self.implicit_functions.get(str(name))
            how = (f" (as first used, undeclared, at line {first[0]}, column {first[1]})"
                   if first else "")
            raise self.error(f"function {name!r} takes {want} argument(s){how}, found {len(args)}",
                             name, node)
        return FuncTerm(str(name), args)

    def amount(self, node, scope: set[str]) -> float | FuncTerm:
        if isinstance(node, Sym):
            try:
                return float(node)
            except ValueError:
                raise self.error(f"expected a number or a function term, found {node!r}", node) from None
        return self.func_term(node, scope)


def sections(node: SList, reader: Reader, allowed: tuple[str, ...], what: str) -> list[SList]:
    """The `(:keyword ...)` sections of a `define`, each checked against the allowed keywords."""
    out = []
    for sec in node[2:]:
        sec = reader.slist(sec, f"a section such as ({allowed[0]} ...)", node)
        key = sec[0] if sec else None
        if not isinstance(key, Sym) or key not in allowed:
            raise reader.error(f"unknown keyword {str(key)!r} in {what}; expected one of "
                               f"{', '.join(allowed)}", key if key is not None else sec, sec)
        out.append(sec)
    return out


def keyword_args(node: SList, reader: Reader, allowed: tuple[str, ...], start: int = 2
                 ) -> dict[str, object]:
    """`:key value` pairs after a name, e.g. in `(:action NAME :parameters (...) ...)`."""
    out: dict[str, object] = {}
    i = start
    while i < len(node):
        key = node[i]
        if not isinstance(key, Sym) or key not in allowed:
            raise reader.error(f"unknown keyword {str(key)!r}; expected one of {', '.join(allowed)}",
                               key, node)
        if i + 1 >= len(node):
            raise reader.error(f"expected a value after {key}", key, node)
        out[str(key)] = node[i + 1]
        i += 2
    return out
