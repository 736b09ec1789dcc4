"""A planning session: scene after scene in one simulator, same answers as fresh solves."""
from __future__ import annotations

import pybullet as p
import pytest

from treetamp.planner import solve
from treetamp.session import Session
from treetamp.world.generate import generate_scenes
from treetamp.world.scenario import load_scenario
from treetamp.world.sim import World


def _specs():
    # Many boxes first, then few: a reload must leave nothing of the previous scene behind.
    return (generate_scenes("cluttered", 2, 3) + generate_scenes("open", 2, 3)
            + generate_scenes("blocked", 2, 3) + generate_scenes("unreachable", 1, 3))


@pytest.mark.parametrize("policy", ["random", "learned"])
def test_session_gives_the_plans_of_fresh_solves(policy):
    with Session() as s:
        for spec in _specs():
            fresh = solve(spec, policy=policy, seed=4, time_limit=30)
            again = s.solve(spec, policy=policy, seed=4, time_limit=30)
            assert again.solved == fresh.solved, spec.name
            assert again.validated == fresh.validated, spec.name
            assert again.plan == fresh.plan, spec.name
            assert again.stats == fresh.stats, spec.name
            assert again.failure == fresh.failure, spec.name


def test_reload_rebuilds_exactly_the_new_scene():
    first, second = load_scenario("cluttered-demo"), load_scenario("open-demo")
    w = World(first)
    try:
        w.apply_base((0.3, -1.0, 0.5))
        w.save()
        w.reload(second)
        fresh = World(second)
        try:
            assert set(w.bodies) == set(fresh.bodies)
            assert p.getNumBodies(physicsClientId=w.cid) == p.getNumBodies(physicsClientId=fresh.cid)
            assert w.base == fresh.base and w.arm == fresh.arm and w.held is None
            assert w.box_poses == fresh.box_poses
            assert w.counters.collision_checks == 0
            for name in w.bodies:
                a = p.getAABB(w.bodies[name], physicsClientId=w.cid)
                b = p.getAABB(fresh.bodies[name], physicsClientId=fresh.cid)
                assert list(a[0] + a[1]) == pytest.approx(list(b[0] + b[1]), abs=1e-9), name
            # The same checks see the same world.
            for base in [(-1.2, 0.0, 0.0), (0.0, 0.0, 0.0), (0.9, 0.45, 3.0)]:
                assert w.collision.base_check(base) == fresh.collision.base_check(base)
        finally:
            fresh.close()
    finally:
        w.close()


def test_a_scene_solved_again_reuses_its_views_and_plans_the_same():
    spec = generate_scenes("blocked", 1, 8)[0]
    fresh = solve(spec, policy="learned", seed=2, time_limit=30)
    with Session() as s:
        first = s.solve(spec, policy="learned", seed=2, time_limit=30)
        memo = dict(s._views)
        again = s.solve(spec, policy="learned", seed=2, time_limit=30)
        assert any(key[0] == spec and key[1] == "box0" for key in memo)
        assert s._views.keys() == memo.keys()          # nothing recomputed under a new key
    assert first.plan == again.plan == fresh.plan
    assert first.stats == fresh.stats
    # The reused view skips its hand probes: fewer collision checks, nothing else differs.
    assert again.stats["collision_checks"] < first.stats["collision_checks"]
    assert {k: v for k, v in again.stats.items() if k != "collision_checks"} == \
        {k: v for k, v in first.stats.items() if k != "collision_checks"}
