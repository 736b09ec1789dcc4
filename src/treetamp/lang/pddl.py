"""Read `domain.pddl` and `problem.pddl` (the PDDLStream subset of PDDL, temporal excluded)."""
from __future__ import annotations

from pathlib import Path

from treetamp.lang.ast import (Action, Atom, Axiom, Domain, Exists, Forall, ForallEffect, Imply,
                               Not, Or, Param, Problem, StreamFile, When, action_formulas, subeffects,
                               subformulas)
from treetamp.lang.reader import Reader, keyword_args, sections
from treetamp.lang.sexpr import SList, Sym, parse_sexpr

DOMAIN_SECTIONS = (":requirements", ":types", ":constants", ":predicates", ":functions",
                   ":action", ":derived")
PROBLEM_SECTIONS = (":domain", ":objects", ":init", ":goal", ":metric", ":requirements")
KNOWN_REQUIREMENTS = {":strips", ":typing", ":equality", ":negative-preconditions",
                      ":disjunctive-preconditions", ":existential-preconditions",
                      ":universal-preconditions", ":quantified-preconditions",
                      ":conditional-effects", ":derived-predicates", ":action-costs", ":adl",
                      ":numeric-fluents"}


def _header(node: SList, reader: Reader, kind: str) -> str:
    if not node or node[0] != "define":
        raise reader.error(f"expected '(define ({kind} NAME) ...)'", node[0] if node else node, node)
    head = node[1] if len(node) > 1 else None
    if not isinstance(head, SList) or len(head) != 2 or head[0] != kind:
        raise reader.error(f"expected '({kind} NAME)' after 'define'", head, node)
    return str(reader.symbol(head[1], f"a {kind} name", head))


def parse_domain(text: str, file: str = "<domain>", base: Domain | None = None) -> Domain:
    """A domain; with `base`, an extension of it: the text may use base's predicates,
    functions, types and constants, and the result is base plus what the text adds (an
    action of the same name replaces base's; axioms add rules)."""
    reader = Reader(file, declare_functions=True)
    node = parse_sexpr(text, file)
    name = _header(node, reader, "domain")
    secs = sections(node, reader, DOMAIN_SECTIONS, "a domain")
    requirements: list[str] = list(base.requirements) if base else []
    types: dict[str, str] = dict(base.types) if base else {}
    constants: tuple[Param, ...] = base.constants if base else ()
    if base is not None:
        reader.predicates.update(base.predicates)
        reader.functions.update(base.functions)
        reader.constants |= {c.name for c in base.constants}
    for sec in secs:
        key = sec[0]
        if key == ":requirements":
            for r in sec[1:]:
                r = reader.symbol(r, "a requirement such as :strips", sec)
                if r not in KNOWN_REQUIREMENTS:
                    raise reader.error(f"unknown requirement {r!r}; expected one of "
                                       f"{', '.join(sorted(KNOWN_REQUIREMENTS))}", r, sec)
                if str(r) not in requirements:
                    requirements.append(str(r))
        elif key == ":types":
            for p in reader.typed_list(sec[1:], False, sec):
                types[p.name] = p.type
        elif key == ":constants":
            constants = constants + reader.typed_list(sec[1:], False, sec)
            reader.constants |= {c.name for c in constants}
        elif key == ":predicates":
            for p in sec[1:]:
                p = reader.slist(p, "a predicate declaration such as (On ?x ?y)", sec)
                pname = reader.symbol(p[0], "a predicate name", p) if p else None
                if pname is None:
                    raise reader.error("expected a predicate declaration, found '()'", p)
                reader.predicates[str(pname)] = reader.typed_list(p[1:], True, p)
        elif key == ":functions":
            items = [x for x in sec[1:] if not (isinstance(x, Sym) and x in ("-", "number"))]
            for f in items:
                f = reader.slist(f, "a function declaration such as (Dist ?a ?b)", sec)
                fname = reader.symbol(f[0], "a function name", f) if f else None
                if fname is None:
                    raise reader.error("expected a function declaration, found '()'", f)
                reader.functions[str(fname)] = reader.typed_list(f[1:], True, f)
    for p in list(types.values()) + [c.type for c in constants]:
        if p != "object" and p not in types:
            types[p] = "object"
    # Derived heads may be used before their rule; PDDLStream also tolerates them undeclared.
    for sec in secs:
        if sec[0] == ":derived" and len(sec) > 1 and isinstance(sec[1], SList) and sec[1]:
            head = sec[1]
            if str(head[0]) not in reader.predicates:
                reader.warn(f"derived predicate {head[0]!r} is not declared in (:predicates ...)", head)
                reader.predicates[str(head[0])] = reader.typed_list(head[1:], True, head)
    actions = tuple(_action(sec, reader) for sec in secs if sec[0] == ":action")
    axioms = tuple(_axiom(sec, reader) for sec in secs if sec[0] == ":derived")
    if base is not None:
        own = {a.name for a in actions}
        actions = tuple(a for a in base.actions if a.name not in own) + actions
        axioms = base.axioms + axioms
    _lax_requirements(reader, requirements, actions, axioms, node)
    return Domain(name, tuple(requirements), types, constants, dict(reader.predicates),
                  dict(reader.functions), actions, axioms, file, tuple(reader.warnings))


def _action(sec: SList, reader: Reader) -> Action:
    if len(sec) < 2:
        raise reader.error("expected an action name after :action", sec)
    name = reader.symbol(sec[1], "an action name", sec)
    kw = keyword_args(sec, reader, (":parameters", ":precondition", ":effect"))
    params = reader.typed_list(reader.slist(kw.get(":parameters", SList()), "the parameters", sec),
                               True, sec)
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise reader.error(f"action {name!r} declares a parameter twice", sec)
    scope = set(names)
    pre = reader.formula(kw[":precondition"], scope) if ":precondition" in kw else reader.formula(SList(), scope)
    eff = reader.effects(kw[":effect"], scope) if ":effect" in kw else ()
    return Action(str(name), params, pre, eff)


def _axiom(sec: SList, reader: Reader) -> Axiom:
    if len(sec) != 3:
        raise reader.error("expected '(:derived (HEAD ?args) FORMULA)'", sec)
    head = reader.slist(sec[1], "the derived predicate's head", sec)
    params = reader.typed_list(head[1:], True, head)
    scope = {p.name for p in params}
    return Axiom(Atom(str(head[0]), tuple(p.name for p in params)), params,
                 reader.formula(sec[2], scope))


def _lax_requirements(reader: Reader, reqs: list[str], actions, axioms, node) -> None:
    """PDDLStream's domains use features without declaring them: warn, don't fail."""
    formulas = [f for a in actions for f in action_formulas(a)]
    formulas += [f for ax in axioms for f in subformulas(ax.body)]
    effects = [e for a in actions for e in subeffects(a.effects)]
    used = {type(f) for f in formulas} | {type(e) for e in effects}
    needs = {":derived-predicates": bool(axioms),
             ":equality": any(isinstance(f, Atom) and f.predicate == "=" for f in formulas),
             ":conditional-effects": When in used,
             ":disjunctive-preconditions": Or in used or Imply in used,
             ":existential-preconditions": Exists in used,
             ":universal-preconditions": Forall in used or ForallEffect in used,
             ":negative-preconditions": Not in used}
    have = set(reqs)
    if ":adl" in have:
        have |= {":equality", ":conditional-effects", ":existential-preconditions",
                 ":universal-preconditions", ":negative-preconditions", ":disjunctive-preconditions"}
    if ":quantified-preconditions" in have:
        have |= {":existential-preconditions", ":universal-preconditions"}
    for req, needed in needs.items():
        if needed and req not in have:
            reader.warn(f"the domain uses {req} without declaring it in :requirements", node)


def parse_problem(text: str, domain: Domain, file: str = "<problem>",
                  streams: StreamFile | None = None) -> Problem:
    """Initial facts may use the stream file's predicates too (Graspable, Pose, ...)."""
    predicates = dict(domain.predicates)
    if streams is not None:
        for name, arity in streams.predicate_arities().items():
            predicates.setdefault(name, tuple(Param(f"?x{i}") for i in range(arity)))
    reader = Reader(file, predicates=predicates, functions=dict(domain.functions),
                    constants={c.name for c in domain.constants})
    node = parse_sexpr(text, file)
    name = _header(node, reader, "problem")
    secs = sections(node, reader, PROBLEM_SECTIONS, "a problem")
    by_key = {str(s[0]): s for s in secs}
    dom = by_key.get(":domain")
    dname = str(reader.symbol(dom[1], "the domain name", dom)) if dom is not None and len(dom) > 1 else domain.name
    if dname != domain.name:
        raise reader.error(f"problem is for domain {dname!r}, but the domain is {domain.name!r}", dom)
    objects = reader.typed_list(by_key[":objects"][1:], False, by_key[":objects"]) if ":objects" in by_key else ()
    for o in objects:
        if o.type != "object" and o.type not in domain.types:
            raise reader.error(f"object {o.name!r} has unknown type {o.type!r}", by_key[":objects"])
    reader.constants |= {o.name for o in objects}
    init, numeric = [], []
    for fact in (by_key[":init"][1:] if ":init" in by_key else ()):
        fact = reader.slist(fact, "an initial fact such as (On a b)", by_key[":init"])
        if fact and fact[0] == "=" and len(fact) == 3 and isinstance(fact[1], SList):
            value = reader.amount(fact[2], set())
            if not isinstance(value, float):
                raise reader.error("expected a number as the value of a function", fact[2], fact)
            numeric.append((reader.func_term(fact[1], set()), value))
        else:
            init.append(reader.atom(fact, set()))
    if ":goal" not in by_key or len(by_key[":goal"]) != 2:
        raise reader.error("expected '(:goal FORMULA)'", by_key.get(":goal", node))
    goal = reader.formula(by_key[":goal"][1], set())
    metric = None
    if ":metric" in by_key:
        m = by_key[":metric"]
        if len(m) != 3 or m[1] not in ("minimize", "maximize"):
            raise reader.error("expected '(:metric minimize (total-cost))'", m)
        metric = (str(m[1]), reader.func_term(m[2], set()))
    return Problem(name, dname, objects, tuple(init), tuple(numeric), goal, metric, file)


def load_domain(path: str | Path) -> Domain:
    return parse_domain(Path(path).read_text(), str(path))


def load_problem(path: str | Path, domain: Domain, streams: StreamFile | None = None) -> Problem:
    return parse_problem(Path(path).read_text(), domain, str(path), streams)
