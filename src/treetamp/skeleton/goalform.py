"""The goal as the top-k planner is asked it: axioms kept or dropped, a guarded or plain
goal, bound universal preconditions, and the real reading of a goal that is a test."""
from __future__ import annotations

from dataclasses import replace

from treetamp.lang.ast import (And, Atom, Axiom, Domain, Exists, Forall, Formula, Imply, Not, Or,
                               Problem, StreamFile, When, subeffects, subformulas)


def goal_tests(domain: Domain, streams: StreamFile, goal: Formula) -> set[str]:
    """Predicates of test streams (no outputs) that the goal reads, itself or through axioms."""
    tests = {c.predicate for s in streams.streams if not s.outputs for c in s.certified}
    if not tests:
        return set()
    read = {x.predicate for x in subformulas(goal) if isinstance(x, Atom)}
    frontier = set(read)
    while frontier:
        pred = frontier.pop()
        for ax in domain.axioms:
            if ax.head.predicate == pred:
                new = {x.predicate for x in subformulas(ax.body) if isinstance(x, Atom)} - read
                read |= new
                frontier |= new
    return tests & read


REAL = "@real"


def real_reading(axioms: tuple[Axiom, ...], goal: Formula, tests: set[str], opt
                 ) -> tuple[Formula, tuple[Axiom, ...], tuple[tuple[str, ...], ...], dict]:
    """The goal as it reads with only the real facts of the goal tests: each test predicate P
    becomes P@real, whose facts are P's facts over real objects only (`facts`), and each
    derived predicate that reads one, transitively, gets a copy H@real over the renamed body.
    Returns (goal, the copied axioms, the P@real facts, their predicates' parameters)."""
    from treetamp.lang.ast import Param
    from treetamp.skeleton.types import is_placeholder

    dep = set(tests)
    changed = True
    while changed:
        changed = False
        for ax in axioms:
            if ax.head.predicate not in dep and any(
                    isinstance(x, Atom) and x.predicate in dep for x in subformulas(ax.body)):
                dep.add(ax.head.predicate)
                changed = True
    arity: dict[str, int] = {}
    for f in [goal] + [ax.body for ax in axioms]:
        for x in subformulas(f):
            if isinstance(x, Atom) and x.predicate in dep:
                arity[x.predicate] = len(x.args)
    for ax in axioms:
        if ax.head.predicate in dep:
            arity[ax.head.predicate] = len(ax.head.args)

    def rename(f: Formula) -> Formula:
        if isinstance(f, Atom):
            return Atom(f.predicate + REAL, f.args) if f.predicate in dep else f
        if isinstance(f, Not):
            return Not(rename(f.arg))
        if isinstance(f, (And, Or)):
            return type(f)(tuple(rename(p) for p in f.parts))
        if isinstance(f, Imply):
            return Imply(rename(f.condition), rename(f.consequence))
        if isinstance(f, (Exists, Forall)):
            return type(f)(f.params, rename(f.body))
        return f

    copies = tuple(Axiom(rename(ax.head), ax.params, rename(ax.body)) for ax in axioms
                   if ax.head.predicate in dep)
    facts = tuple(sorted((f[0] + REAL,) + f[1:] for f in opt.facts.all()
                         if f[0] in tests and not any(is_placeholder(a) for a in f[1:])))
    params = {p + REAL: tuple(Param(f"?x{i}") for i in range(n)) for p, n in arity.items()}
    return rename(goal), copies, facts, params


def used_axioms(domain: Domain, goal: Formula) -> Domain:
    """The domain without the axioms that neither the goal, nor any precondition or effect
    condition, nor a kept axiom needs. A domain's `(On ?o ?s)` serves only goals that say
    On: a problem without one plans with LM-cut, which any axiom would rule out."""
    def atoms(f: Formula) -> set[str]:
        return {x.predicate for x in subformulas(f) if isinstance(x, Atom)}

    heads = {ax.head.predicate for ax in domain.axioms}
    if not heads:
        return domain
    wanted = atoms(goal)
    for a in domain.actions:
        wanted |= atoms(a.precondition)
        for e in subeffects(a.effects):
            if isinstance(e, When):
                wanted |= atoms(e.condition)
    kept: set[str] = set()
    frontier = wanted & heads
    while frontier:
        pred = frontier.pop()
        kept.add(pred)
        for ax in domain.axioms:
            if ax.head.predicate == pred:
                frontier |= (atoms(ax.body) & heads) - kept
    if kept == heads:
        return domain
    return replace(domain, axioms=tuple(ax for ax in domain.axioms if ax.head.predicate in kept))


def needs_blind(domain: Domain) -> bool:
    """Axioms or conditional effects rule out LM-cut in Fast Downward."""
    return bool(domain.axioms) or any(isinstance(e, When) for a in domain.actions
                                      for e in subeffects(a.effects))


def guard_goal(domain: Domain, problem: Problem, guard: Formula | None = None
               ) -> tuple[Domain, Problem]:
    """Forbid every action once the goal holds, so the planner never returns plans that reach
    the goal, undo it and reach it again (K* otherwise spends most of its plans on those).

    The guard is `(not GOAL)` in every precondition; goal objects become domain constants so
    the domain may name them. Fast Downward splits the disjunction this makes into operators.
    `guard` reads "the goal holds" otherwise than the goal itself (real_reading).
    """
    goal_objects = {a for f in subformulas(problem.goal) if isinstance(f, Atom)
                    for a in f.args if not a.startswith("?")}
    constants = domain.constants + tuple(o for o in problem.objects if o.name in goal_objects)
    objects = tuple(o for o in problem.objects if o.name not in goal_objects)
    reading = guard
    guard = Not(problem.goal if reading is None else reading)
    axioms, predicates = domain.axioms, domain.predicates
    negative = any(isinstance(f, Not) for f in subformulas(problem.goal))
    # or / imply / exists / forall: Fast Downward's translator makes axioms of such a goal
    # (LM-cut then refuses the task: exit 34), so it gets the derived atom below, and blind().
    quantified = any(isinstance(f, (Or, Imply, Exists, Forall)) for f in subformulas(problem.goal))
    if not _literal(problem.goal) and (domain.axioms or negative or quantified):
        # (not GOAL) of a conjunction is a disjunction, which Fast Downward splits into one
        # operator per disjunct: K* then returns every plan once per combination of copies
        # (2^5 of the same 5-action plan). A derived goal atom keeps one operator per action;
        # axioms already rule out LM-cut, so it costs nothing there.
        head = Atom(GOAL_PREDICATE, ())
        goal_axioms = _goal_axioms(problem.goal)
        if reading is not None:
            goal_axioms += _goal_axioms(reading, GUARD_PREDICATE)
        axioms = axioms + goal_axioms
        predicates = {**predicates, **{ax.head.predicate: () for ax in goal_axioms}}
        guard = Not(head if reading is None else Atom(GUARD_PREDICATE, ()))
        # Fast Downward's translator refuses negative goals next to axioms; the derived atom
        # is the goal it plans for (the builder checks plans against the real goal).
        problem = replace(problem, goal=head)
    elif isinstance(problem.goal, And) and len(problem.goal.parts) > GUARD_MAX_PARTS:
        # A plain goal of many facts: Fast Downward splits (not GOAL) into one copy of every
        # operator per fact, and K* then lists each plan once per combination of copies, and
        # the translation grows with them (20 copies for sorting 20 boxes: 14 s, against 1.5 s
        # without). A plan that reaches the goal and goes on costs more than its prefix, so K*
        # answers it after the cheaper ones, and the builder rejects it ("early-goal"): no
        # guard then. Below the threshold the guard pays: without it the continuations of the
        # cheapest plan fill small answers (a put-back scene of one pair: 1 skeleton and 3
        # early-goal plans at k=4, the put-back plan not among them).
        return replace(domain, constants=constants), replace(problem, objects=objects)
    actions = tuple(replace(a, precondition=And((a.precondition, guard))) for a in domain.actions)
    return (replace(domain, constants=constants, actions=actions, axioms=axioms, predicates=predicates),
            replace(problem, objects=objects))



# Measured: nonmonotonic, 4 pairs (8 goal facts), learned: 9.3 / 22.4 s unguarded against
# 17.3 / 44.5 s guarded (2 scenes); kitchen-demo (5 facts), random, seeds 0-3: 36 / 21 / 3 /
# 14 s guarded against 143 / 32 / 75 / >150 s unguarded.
GUARD_MAX_PARTS = 6
GOAL_PREDICATE = "treetamp-goal-reached"
GUARD_PREDICATE = "treetamp-goal-reached-really"


def _goal_axioms(goal: Formula, name: str = GOAL_PREDICATE) -> tuple[Axiom, ...]:
    """The goal as derived atoms: `treetamp-goal-reached`, and one atom of its own for each
    conjunct that quantifies. The translator grounds one axiom as one rule: over
    `(and (exists (?c) (AtLoc ?c l0)) (exists (?c) (AtLoc ?c l1)) (exists (?c) (AtLoc ?c l2)))`
    it joins the three (255 carrots cubed in PDDLStream's `wild`, minutes); split, each is a
    rule over 255."""
    parts = goal.parts if isinstance(goal, And) else (goal,)
    out, body = [], []
    for i, part in enumerate(parts):
        if len(parts) > 1 and any(isinstance(f, (Exists, Forall)) for f in subformulas(part)):
            head = Atom(f"{name}-{i}", ())
            out.append(Axiom(head, (), part))
            body.append(head)
        else:
            body.append(part)
    return tuple(out) + (Axiom(Atom(name, ()), (), And(tuple(body))),)


def _literal(f: Formula) -> bool:
    return isinstance(f, Atom) or (isinstance(f, Not) and isinstance(f.arg, Atom)) or (
        isinstance(f, And) and len(f.parts) == 1 and _literal(f.parts[0]))





def bound_foralls(domain: Domain, streams: StreamFile) -> Domain:
    """The planner's copy of the domain: in `(forall (?b2 ?p2) (imply COND (CFree ?b ?p ?b2 ?p2)))`
    COND also gets the domain facts of the stream certifying CFree, e.g. `(Pose ?b ?p)`.

    The certified fact implies those facts, so only assignments where they hold can matter;
    without them Fast Downward grounds the forall's axiom for ?b ?p over every object pair
    (2.8 s per planner call on PDDLStream's 2-D `blocked`). The planner sees a relaxation at
    worst; SkeletonBuilder replays every plan against the original precondition.
    """
    certifiers: dict[str, list] = {}
    for st in streams.streams:
        for a in st.certified:
            certifiers.setdefault(a.predicate, []).append((st, a))

    def implied(atom: Atom) -> tuple[Atom, ...]:
        cands = certifiers.get(atom.predicate, [])
        if len(cands) != 1:
            return ()
        st, cert = cands[0]
        subst = dict(zip(cert.args, atom.args))
        out = []
        for d in st.domain:
            if all(x in subst for x in d.args):
                out.append(Atom(d.predicate, tuple(subst[x] for x in d.args)))
        return tuple(out)

    def rewrite(f: Formula) -> Formula:
        if isinstance(f, Forall) and isinstance(f.body, Imply) and isinstance(f.body.consequence, Atom):
            extra = implied(f.body.consequence)
            if extra:
                return Forall(f.params, Imply(And((f.body.condition,) + extra), f.body.consequence))
            return f
        if isinstance(f, And):
            return And(tuple(rewrite(p) for p in f.parts))
        return f

    actions = tuple(replace(a, precondition=rewrite(a.precondition)) for a in domain.actions)
    return replace(domain, actions=actions) if actions != domain.actions else domain
