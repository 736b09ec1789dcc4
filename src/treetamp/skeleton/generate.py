"""Top-k skeletons: instantiate optimistically, ask K* for plans, keep K distinct loopless ones."""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Collection

from treetamp.lang.ast import (And, Atom, Axiom, Domain, Exists, Forall, Formula, Imply, Not, Or,
                               Problem, StreamFile, When, subeffects, subformulas)
from treetamp.lang.writer import NameMap, domain_to_pddl, problem_to_pddl
from treetamp.skeleton.instantiate import SMALL, condition_on_fluents, instantiate, optimistic_problem
from treetamp.skeleton.kstar import DEFAULT_HEURISTIC, PlannerError, PlannerTimeout, one_plan, top_k
from treetamp.skeleton.plaingoal import plain_goal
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
    satisficed: bool = False             # answered by the satisficing search's one plan
    instances: int = 0
    levels: int = 0
    time_s: float = 0.0


def generate_skeletons(domain: Domain, streams: StreamFile, problem: Problem, k: int = 10,
                       max_levels: int = 8, max_ask: int = 2000, timeout_s: float = 60.0,
                       decided: Collection[tuple[str, tuple[str, ...]]] = (),
                       cheapest_only: bool = False) -> SkeletonReport:
    """The K cheapest distinct, loopless skeletons (fewer when the plan space runs out).

    Top-k planners return the same skeleton under other placeholder names and the same plan
    with loops inserted, so we ask for more plans (doubling) until K survive.
    """
    start = time.perf_counter()
    domain, streams = condition_on_fluents(domain, streams)
    opt = instantiate(domain, streams, problem, max_levels=max_levels, decided=decided,
                      deadline=time.monotonic() + timeout_s)
    _in_time(opt, timeout_s, start)
    constants = {t.name: v for t, v in problem.numeric_init if not t.args}
    # Axioms nothing needs are dropped for the planner and the replay alike: deriving an
    # unused (On ?o ?s) in every replayed state was a third of a pick problem's skeleton time.
    replayed = used_axioms(domain, problem.goal)
    report = SkeletonReport([], instances=len(opt.instances), levels=opt.levels)
    oproblem = optimistic_problem(problem, opt)
    # The planner's goal, when it has many facts: derived atoms the optimistic facts pin down
    # become plain facts, so the axioms can go and LM-cut plans (skeleton/plaingoal.py); blind()
    # does not reach plans that long. A small goal keeps its derived atoms and the guard of
    # one derived goal atom (guard_goal): blind() answers such plans quickly, where LM-cut with
    # the guard split per fact took distractors' K* from 9 to 22 s.
    bound = bound_foralls(domain, streams)
    big = isinstance(problem.goal, And) and len(problem.goal.parts) > GUARD_MAX_PARTS
    pproblem = plain_goal(bound, oproblem) if big else oproblem
    planned = used_axioms(bound, pproblem.goal)
    _ask_space(report, guard_goal(planned, pproblem), SkeletonBuilder(replayed, streams, problem, opt),
               constants, k, max_ask, timeout_s, start, satisficing_first=cheapest_only)
    tests = goal_tests(replayed, streams, problem.goal)
    if report.planner_exhausted and len(report.skeletons) < k and tests:
        # The goal is a test (rmmp's GoalState, unfactored's SatisfiesGoal): optimistically
        # true after the first move, so the guard and the early-goal rule left one plan. Asked
        # again with the tests' real facts only in the guard, the plans that pass through
        # optimistic goal states come too (the test may fail there).
        goal, axioms, facts, arities = real_reading(replayed.axioms, problem.goal, tests, opt)
        relaxed = replace(replayed, axioms=replayed.axioms + axioms,
                          predicates={**replayed.predicates, **arities})
        strict = list(report.skeletons)
        builder = SkeletonBuilder(relaxed, streams, problem, opt, early_goal=goal, early_facts=facts)
        builder.seen = {tuple(map(str, sk.operators)) for sk in strict}
        planned = used_axioms(bound, problem.goal)
        guarded = guard_goal(replace(planned, axioms=planned.axioms + axioms,
                                     predicates={**planned.predicates, **arities}),
                             replace(oproblem, init=oproblem.init + tuple(Atom(f[0], f[1:]) for f in facts)),
                             guard=goal)
        _ask_space(report, guarded, builder, constants, k - len(strict), max_ask, timeout_s, start)
        report.skeletons = strict + [replace(sk, index=len(strict) + i)
                                     for i, sk in enumerate(report.skeletons)]
    report.time_s = time.perf_counter() - start
    return report


def _in_time(opt, timeout_s: float, start: float) -> None:
    """PlannerTimeout when the budget is spent and the optimistic problem is large: writing
    it out (1 s for unfactored's 20,000 instances) and replaying plans would overrun it. A
    small one goes on (milliseconds), so a cached answer is still served."""
    if len(opt.instances) >= SMALL and time.perf_counter() - start >= timeout_s:
        raise PlannerTimeout("no time left for the top-k planner")


def _ask_space(report: SkeletonReport, guarded: tuple[Domain, Problem], builder: SkeletonBuilder,
               constants: dict, k: int, max_ask: int, timeout_s: float, start: float,
               satisficing_first: bool = False) -> None:
    """Ask K* for plans of the guarded problem, doubling, until k skeletons survive the
    builder or the space runs out; the report gets the skeletons and the counts.

    `satisficing_first` (only the cheapest plans are wanted: a targeted question): the
    satisficing search is asked first, and its plan is the answer when it is longer than
    TARGETED_PLAN_MAX actions. A conjunction of independent parts (clutter of 18: six
    targets, each behind its own boxes) makes K*'s A* close every interleaving of the parts
    before it reaches the cost of any plan (LM-cut h = 36, plans cost 48: f = 42 after 64 s,
    and no answer in 90 s); the satisficing search answers in 0.1 s with a 48-action plan.
    A short plan goes to K* as before (its top k: which of two boxes first, ...)."""
    names = NameMap()
    gdomain, gproblem = guarded
    # The planner never sees a problem's name (output.sas has none): one fixed name lets the
    # scenes of a family that pose the same problem share plancache entries.
    dom_text = domain_to_pddl(gdomain, names, constants)
    prob_text = problem_to_pddl(replace(gproblem, name=PROBLEM_NAME), gdomain, names)
    _in_time(builder.opt, timeout_s, start)
    ask = max(k, 1)
    heuristic = "blind()" if needs_blind(gdomain) else DEFAULT_HEURISTIC
    replay_cache = builder.replay_cache
    first = None
    if satisficing_first:
        first = one_plan(dom_text, prob_text, timeout_s=timeout_s - (time.perf_counter() - start))
    # No plan at all (the satisficing search ran out of space): K* has none either, and
    # proving it took A* 74 s on clutter18-0-001's "every blocker" question once a blocker
    # nobody can take was refuted (search/stuck.py).
    satisficed = first is not None and (first.exhausted or (
        bool(first.plans) and len(first.plans[0].actions) > TARGETED_PLAN_MAX))
    # Each doubled answer starts again from the cheapest plan: counts and duplicates are
    # per answer, on top of what the report had before this space.
    seen0, rejected0, plans0 = set(builder.seen), Counter(report.rejected), report.plans_seen
    while True:
        try:
            # The budget bounds the translation too (kstar: PlannerTimeout past it).
            result = first if satisficed else top_k(
                dom_text, prob_text, ask, heuristic=heuristic,
                timeout_s=timeout_s - (time.perf_counter() - start))
        except PlannerTimeout:
            raise
        except PlannerError as exc:
            # Exit 34, "unsupported": the translator made axioms that needs_blind did not
            # foresee (a forall it compiled away); the same question with blind() is answered.
            if heuristic == "blind()" or "(exit 34)" not in str(exc):
                raise
            heuristic = "blind()"
            continue
        report.planner_calls += 1
        # A fresh builder per answer (its duplicate set), the replayed states kept.
        builder = SkeletonBuilder(builder.domain, builder.streams, builder.problem, builder.opt,
                                  builder.early_goal, builder.early_facts)
        builder.replay_cache, builder.seen = replay_cache, set(seen0)
        found: list[Skeleton] = []
        rejected: Counter = Counter()
        last_new = -1
        large = len(builder.opt.instances) >= SMALL
        for i, plan in enumerate(result.plans):
            if large and time.perf_counter() - start >= timeout_s:
                break            # the replays of a large problem would overrun the budget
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
        report.skeletons, report.rejected = found, rejected0 + rejected
        report.plans_seen = plans0 + len(result.plans)
        report.exhausted = result.exhausted or stalled
        report.planner_exhausted = result.exhausted
        report.satisficed = report.satisficed or satisficed
        if len(found) >= k or report.exhausted or ask >= max_ask or satisficed:
            return
        ask = min(ask * 2, max_ask)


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
# A targeted question whose satisficing plan is longer than this is answered by that plan
# alone (see _ask_space); rearrange's pocket (12 actions) and clutter of 6 (16) go to K*.
TARGETED_PLAN_MAX = 16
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
