"""treetamp: task-and-motion planning for mobile manipulators."""

__version__ = "0.1.0"


def solve(scene, policy: str = "random", seed: int = 0, time_limit: float = 60.0, **kwargs):
    """Plan a pick for `scene` (built-in name, YAML path or SceneSpec); see planner.solve."""
    from treetamp.planner import solve as _solve

    return _solve(scene, policy=policy, seed=seed, time_limit=time_limit, **kwargs)
