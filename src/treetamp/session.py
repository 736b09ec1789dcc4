"""A planning session: one simulator with the robot loaded, reused for many problems.

A fresh `planner.solve` loads the robot's URDF into a new PyBullet client (~25 ms, most
of a solve's load) and a second one for the replay check. A bench worker, or a program
asking many queries, solves scene after scene: the session keeps both clients and swaps
only the scene's bodies (`World.reload`), so a load costs a few milliseconds. Each
problem still starts from the scene file's state: same seed, same plan as a fresh solve.

    with Session() as s:
        for path in scene_files:
            result = s.solve(path, policy="learned", seed=0)
"""
from __future__ import annotations

import time

from treetamp.planner import SolveResult, check_policy, load_spec, resolve_task, solve_in
from treetamp.search.config import SearchConfig

MAX_VIEWS = 2000            # ~50 kB a view


class Session:
    def __init__(self) -> None:
        self._world = None          # plans
        self._check = None          # replays (never the world that planned)
        self._views: dict = {}      # the learned policy's views by (scene, box, models)
        self._reloads = 0

    def solve(self, scene, policy: str = "learned", seed: int = 0, time_limit: float = 60.0,
              k: int = 10, config: SearchConfig | None = None, validate: bool = True,
              keep_tree: bool = False, task=None) -> SolveResult:
        """As `planner.solve`, in this session's simulator; `scene` and `task` as there."""
        t0 = time.perf_counter()
        spec = load_spec(scene)
        check_policy(policy)
        the_task = resolve_task(spec, task)
        world = self._load(spec)
        check = self._checker(spec) if validate else None
        if len(self._views) > MAX_VIEWS:
            self._views.clear()
        return solve_in(world, spec, t0, policy, seed, time_limit, k, config, validate, keep_tree,
                        check_world=check, views=self._views, task=the_task)

    def _load(self, spec):
        from treetamp.world.client import RELOADS_PER_CLIENT
        from treetamp.world.sim import World

        self._reloads += 1
        if self._reloads > RELOADS_PER_CLIENT:
            self.close()
            self._reloads = 1
        if self._world is None:
            self._world = World(spec)
        else:
            self._world.reload(spec)
        return self._world

    def _checker(self, spec):
        from treetamp.world.sim import World

        if self._check is None:
            self._check = World(spec)      # validate_plan reloads it with the scene anyway
        return self._check

    def close(self) -> None:
        for w in (self._world, self._check):
            if w is not None:
                w.close()
        self._world = self._check = None

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
