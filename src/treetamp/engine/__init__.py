"""The engine for any PDDLStream-style problem: domain + stream PDDL, Python streams, `solve`.

    from treetamp.engine import make_problem, solve, Generator, Test
    problem = make_problem(domain_pddl, stream_pddl, init, goal, stream_map)
    solution = solve(problem, seed=0, time_limit=10)

`treetamp.pddlstream` offers the same engine under PDDLStream's own names.
"""
from treetamp.engine.kinds import Cost, Failed, Function, Generator, ListFn, Sampler, Test
from treetamp.engine.problem import Problem, make_problem, problem_from_pddl
from treetamp.engine.solve import PlanAction, Solution, solve

__all__ = ["Cost", "Failed", "problem_from_pddl", "Function", "Generator", "ListFn", "Sampler", "Test", "Problem", "make_problem",
           "PlanAction", "Solution", "solve"]
