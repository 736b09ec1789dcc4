"""Top-k skeletons: instantiate optimistically, ask K* for plans, keep K distinct loopless ones."""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Collection

from treetamp.lang.ast import (And, Atom, Axiom, Domain, Forall, Formula, Imply, Not, Problem,
                               StreamFile, When, subeffects, subformulas)
from treetamp.lang.writer import NameMap, domain_to_pddl, problem_to_pddl
from treetamp.skeleton.instantiate import instantiate, optimistic_problem
from treetamp.skeleton.kstar import DEFAULT_HEURISTIC, top_k
from treetamp.skeleton.plans import Rejected, SkeletonBuilder
from treetamp.skeleton.types import Skeleton

PROBLEM_NAME = "treetamp-skeletons"


@dataclass
class SkeletonReport:
    skeletons: list[Skeleton]
    planner_calls: int = 0
    plans_seen: int = 0
    rejected: Counter = field(default_factory=Counter)
    exhausted: bool = False
    planner_exhausted: bool = False      # K* itself returned fewer plans than asked
    instances: int = 0
    levels: int = 0
    time_s: float = 0.0


def generate_skeletons(domain: Domain, streams: StreamFile, problem: Problem, k: int = 10,
                       max_levels: int = 8, max_ask: int = 2000, timeout_s: float = 60.0,
                       decided: Collection[tuple[str, tuple[str, ...]]] = ()) -> SkeletonReport:
    """The K cheapest distinct, loopless skeletons (fewer when the plan space runs out).

    Top-k planners return the same skeleton under other placeholder names and the same plan
    with loops inserted, so we ask for more plans (doubling) until K survive.
    """
    start = time.perf_counter()
    opt = instantiate(domain, streams, problem, max_levels=max_levels, decided=decided)
    names = NameMap()
    constants = {t.name: v for t, v in problem.numeric_init if not t.args}
    # Axioms nothing needs are dropped for the planner and the replay alike: deriving an
    # unused (On ?o ?s) in every replayed state was a third of a pick problem's skeleton time.
    replayed = used_axioms(domain, problem.goal)
    planned = used_axioms(bound_foralls(domain, streams), problem.goal)
    guarded, oproblem = guard_goal(planned, optimistic_problem(problem, opt))
    # The planner never sees a problem's name (output.sas has none): one fixed name lets the
    # scenes of a family that pose the same problem share plancache entries.
    oproblem = replace(oproblem, name=PROBLEM_NAME)
    dom_text = domain_to_pddl(guarded, names, constants)
    prob_text = problem_to_pddl(oproblem, guarded, names)
    report = SkeletonReport([], instances=len(opt.instances), levels=opt.levels)
    ask = max(k, 1)
    heuristic = "blind()" if needs_blind(guarded) else DEFAULT_HEURISTIC
    while True:
        result = top_k(dom_text, prob_text, ask, heuristic=heuristic,
                       timeout_s=timeout_s - (time.perf_counter() - start))
        report.planner_calls += 1
        replay_cache = builder.replay_cache if report.planner_calls > 1 else {}
        builder = SkeletonBuilder(replayed, streams, problem, opt)
        builder.replay_cache = replay_cache
        found: list[Skeleton] = []
        rejected: Counter = Counter()
        last_new = -1
        for i, plan in enumerate(result.plans):
            actions = [tuple(names.reverse(x) for x in a) for a in plan.actions]
            out = builder.build(actions, plan.cost, len(found))
            if isinstance(out, Rejected):
                rejected[out.reason] += 1
            else:
                found.append(out)
                last_new = i
                if len(found) == k:
                    break
        # Past the loopless plans, K* only returns loops of them. Plans come cheapest first,
        # so when the second half of the answer added no skeleton, asking for twice as many
        # would not either: take the space as exhausted.
        stalled = len(result.plans) >= 2 * (last_new + 1)
        report.skeletons, report.rejected = found, rejected
        report.plans_seen = len(result.plans)
        report.exhausted = result.exhausted or stalled
        report.planner_exhausted = result.exhausted
        if len(found) >= k or report.exhausted or ask >= max_ask:
            break
        ask = min(ask * 2, max_ask)
    report.time_s = time.perf_counter() - start
    return report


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


def guard_goal(domain: Domain, problem: Problem) -> tuple[Domain, Problem]:
    """Forbid every action once the goal holds, so the planner never returns plans that reach
    the goal, undo it and reach it again (K* otherwise spends most of its plans on those).

    The guard is `(not GOAL)` in every precondition; goal objects become domain constants so
    the domain may name them. Fast Downward splits the disjunction this makes into operators.
    """
    goal_objects = {a for f in subformulas(problem.goal) if isinstance(f, Atom)
                    for a in f.args if not a.startswith("?")}
    constants = domain.constants + tuple(o for o in problem.objects if o.name in goal_objects)
    objects = tuple(o for o in problem.objects if o.name not in goal_objects)
    guard: Formula = Not(problem.goal)
    axioms, predicates = domain.axioms, domain.predicates
    negative = any(isinstance(f, Not) for f in subformulas(problem.goal))
    if not _literal(problem.goal) and (domain.axioms or negative):
        # (not GOAL) of a conjunction is a disjunction, which Fast Downward splits into one
        # operator per disjunct: K* then returns every plan once per combination of copies
        # (2^5 of the same 5-action plan). A derived goal atom keeps one operator per action;
        # axioms already rule out LM-cut, so it costs nothing there.
        head = Atom(GOAL_PREDICATE, ())
        axioms = axioms + (Axiom(head, (), problem.goal),)
        predicates = {**predicates, GOAL_PREDICATE: ()}
        guard = Not(head)
        # Fast Downward's translator refuses negative goals next to axioms; the derived atom
        # is the goal it plans for (the builder checks plans against the real goal).
        problem = replace(problem, goal=head)
    actions = tuple(replace(a, precondition=And((a.precondition, guard))) for a in domain.actions)
    return (replace(domain, constants=constants, actions=actions, axioms=axioms, predicates=predicates),
            replace(problem, objects=objects))


GOAL_PREDICATE = "treetamp-goal-reached"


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
