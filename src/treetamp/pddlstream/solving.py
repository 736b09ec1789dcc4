"""PDDLStream's `solve` (and `solve_focused`, `solve_incremental`, `solve_from_pddl`,
`print_solution`) over engine.solve: `(plan, cost, certificate)`, planned again while
WildOutputs bring new facts."""
from __future__ import annotations

import time
from typing import Any

from treetamp.engine.problem import problem_from_pddl
from treetamp.engine.solve import solve as _solve
from treetamp.lang.reader import NotSupported
from treetamp.pddlstream.language import INF, SOLUTIONS, Action, Certificate, PDDLProblem, Solution
from treetamp.pddlstream.problem import WILD_SINK, WildFacts, to_engine

__all__ = ["solve", "solve_focused", "solve_incremental", "solve_from_pddl", "print_solution"]


# -- solving --------------------------------------------------------------------------------
def solve(problem: PDDLProblem, algorithm: str = "adaptive", constraints=None, stream_info=None,
          max_time: float = 60.0, max_iterations=None, success_cost=INF, verbose: bool = False,
          seed: int | None = None, k: int = 5, policy: Any = "random", **kwargs) -> Solution:
    """PDDLStream's `solve`: `(plan, cost, certificate)`; `(None, inf, certificate)` when no
    plan was found. `seed=None` (PDDLStream's behaviour) leaves `random` and `numpy.random`
    as they are; an int makes the solve reproducible. When a WildOutput brings new facts the
    search stops, and the skeletons are planned again with them in the initial state."""
    if constraints is not None and getattr(constraints, "skeletons", None):
        raise NotSupported("PlanConstraints(skeletons=...) is not supported: treetamp chooses "
                           "among K* skeletons itself", "<solve>")
    max_time = 60.0 if max_time is None or max_time == INF else float(max_time)
    start = time.monotonic()
    wild = WildFacts()
    token = WILD_SINK.set(wild)
    try:
        while True:
            wild.fresh = False
            engine_problem = to_engine(problem, wild.facts)
            left = max_time - (time.monotonic() - start)
            sol = _solve(engine_problem, policy=policy, seed=seed, time_limit=max(0.0, left), k=k,
                         stop=lambda: wild.fresh)
            if wild.refused:
                raise NotSupported(wild.refused, "<stream map>")
            if sol.solved or not wild.fresh or max_time - (time.monotonic() - start) <= 0:
                break
    finally:
        WILD_SINK.reset(token)
    if verbose:
        print(f"treetamp: solved={sol.solved} cost={sol.cost:g} stats={sol.stats}")
    facts = [tuple(f) for f in problem.init] + wild.facts + list(sol.facts)
    cert = Certificate(facts, list(sol.facts))
    if not sol.solved:
        return Solution(None, INF, cert)
    plan = [Action(a.name, a.args) for a in sol.plan]
    SOLUTIONS.append(Solution(plan, sol.cost, cert))
    return Solution(plan, sol.cost, cert)


def solve_focused(problem: PDDLProblem, **kwargs) -> Solution:
    return solve(problem, algorithm="focused", **kwargs)


def solve_incremental(problem: PDDLProblem, **kwargs) -> Solution:
    return solve(problem, algorithm="incremental", **kwargs)


def solve_from_pddl(domain_pddl: str, problem_pddl: str, planner=None, max_time: float = 60.0,
                    **kwargs) -> tuple[list | None, float]:
    """A plain PDDL problem (no streams): `(plan, cost)`, plan a list of `(name, args)` with
    the objects' names; `(None, inf)` when there is none."""
    from treetamp.lang.ast import StreamFile
    from treetamp.lang.pddl import parse_domain, parse_problem

    domain = parse_domain(domain_pddl, "<domain>")
    pddl = parse_problem(problem_pddl, domain, "<problem>")
    engine_problem = problem_from_pddl(domain, StreamFile("none", ()), pddl, {})
    sol = _solve(engine_problem, time_limit=60.0 if max_time == INF else max_time)
    if not sol.solved:
        return None, INF
    return [Action(a.name, a.args) for a in sol.plan], sol.cost


def print_solution(solution: Solution) -> None:
    plan, cost, _ = solution
    print(f"Solved: {plan is not None}")
    print(f"Cost: {cost:.3f}")
    if plan is None:
        return
    print(f"Length: {len(plan)}")
    for i, (name, args) in enumerate(plan, 1):
        print(f"{i:2d}) {name} {' '.join(map(_brief, args))}")


def _brief(v: Any) -> str:
    text = str(v).replace("\n", " ")
    return text if len(text) <= 40 else text[:37] + "..."
