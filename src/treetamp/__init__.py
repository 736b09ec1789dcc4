"""treetamp: task-and-motion planning for mobile manipulators."""

import os as _os

__version__ = "0.1.0"

# Before numpy loads (treetamp is usually imported first): the planner's small matrix
# products are 20-50x slower when OpenBLAS threads fight over a loaded 2-core machine.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
_os.environ.setdefault("OMP_NUM_THREADS", "1")


def solve(scene, policy: str = "learned", seed: int = 0, time_limit: float = 60.0, task=None, **kwargs):
    """Plan `scene` (built-in name, YAML path or SceneSpec) under `task` (a registered name,
    a path to a task module or folder, or a Task; default the scene's own, else pick/place);
    see planner.solve."""
    from treetamp.planner import solve as _solve

    return _solve(scene, policy=policy, seed=seed, time_limit=time_limit, task=task, **kwargs)


def Session():  # noqa: N802 - reads as the class it returns
    """A planning session for many problems in one process; see treetamp.session.Session."""
    from treetamp.session import Session as _Session

    return _Session()
