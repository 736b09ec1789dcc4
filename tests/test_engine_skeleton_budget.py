"""The skeleton source and the budget: a large problem is not instantiated again when less
time is left than its last round took (continuous_tamp/unfactored ran 1.25 s past 30 s)."""
from __future__ import annotations

import time
from types import SimpleNamespace

from treetamp.engine import skeletons as S
from treetamp.skeleton.generate import SkeletonReport
from treetamp.skeleton.instantiate import SMALL


def _source(monkeypatch, instances: int, round_s: float, left_s: float):
    calls = []

    def fake_generate(domain, streams, pddl, **kw):
        calls.append(kw["timeout_s"])
        return SkeletonReport([], instances=instances, time_s=round_s)

    monkeypatch.setattr(S, "generate_skeletons", fake_generate)
    problem = SimpleNamespace(domain=None, streams=None)
    src = S.SkeletonSource(problem, None, (), frozenset(), k=5, max_k=160, max_levels=8,
                           timeout_s=left_s)
    return src, calls


def test_a_large_problem_is_not_asked_again_with_less_time_left_than_its_round(monkeypatch):
    src, calls = _source(monkeypatch, SMALL * 10, round_s=2.0, left_s=1.0)
    assert src.plan_round()                # the first round always runs
    src.plan_round()                       # 1 s left, the last round took 2 s: not asked
    assert len(calls) == 1 and src.budget_ended
    assert src.plan_round() is False and list(src) == []


def test_a_small_problem_or_one_with_time_left_is_asked_again(monkeypatch):
    src, calls = _source(monkeypatch, SMALL - 1, round_s=2.0, left_s=1.0)
    src.plan_round()
    src.plan_round()
    assert len(calls) == 2 and not src.budget_ended      # small: cheap, a cache may answer
    src, calls = _source(monkeypatch, SMALL * 10, round_s=0.01, left_s=60.0)
    src.plan_round()
    src.plan_round()
    assert len(calls) == 2 and not src.budget_ended
