"""PDDLStream's names and calling conventions over treetamp's engine: switch by changing imports.

    # from pddlstream.language.generator import from_gen_fn, from_fn, from_test
    # from pddlstream.language.constants import PDDLProblem, And, Equal, TOTAL_COST
    # from pddlstream.algorithms.meta import solve
    from treetamp.pddlstream import (PDDLProblem, And, Equal, TOTAL_COST, from_gen_fn,
                                     from_fn, from_test, solve)

`solve(problem, max_time=...)` returns `(plan, cost, certificate)` with plan actions
`Action(name, args)`, as PDDLStream's does; `solve_focused`, `solve_incremental` and
`solve_from_pddl` (plain PDDL) too. PDDLStream's tuning arguments (algorithm, stream_info,
planner, unit_costs, ...) are accepted and have no effect: the extended tree search has its
own. The names PDDLStream's examples import from its other modules (`read`,
`get_file_path`, `Profiler`, `StreamInfo`, `defer_shared`, `retime_plan`, ...) are here too.

Laxities of PDDLStream kept: initial facts whose predicate neither file declares are
accepted with a warning (nothing can use them); a generator may yield `WildOutput(values,
facts)`: its facts join the initial state and the skeletons are planned again with them.
What the engine does not do is refused up front with `NotSupported` naming the feature:
temporal domains (`:durative-action`), optimizer streams (`(:optimizer ...)`), the 'debug'
stream map, skeleton constraints, actions a WildOutput proposes.
"""
from __future__ import annotations

from treetamp.lang.reader import NotSupported  # noqa: F401 - a PDDLStream feature treetamp lacks
from treetamp.pddlstream.examples_support import *  # noqa: F401,F403
from treetamp.pddlstream.language import *  # noqa: F401,F403
from treetamp.pddlstream.problem import *  # noqa: F401,F403
from treetamp.pddlstream.solving import *  # noqa: F401,F403
