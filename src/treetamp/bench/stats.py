"""Numbers from trials.csv rows: per (family, policy) success and time statistics.

Time statistics use the trials where the planner reached an answer (a plan or "no plan");
trials the bench itself lost (an exception, a dead worker, a hang) count as failures in
the success rate but have no meaningful time, so they are left out of the times and
counted apart. Times are solve's time_s.total: from loading the scene to the plan.
"""
from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from treetamp.bench.trials import BENCH_FAILURES, parse_failure

FAMILY_ORDER = ("open", "blocked", "unreachable", "cluttered")
POLICY_ORDER = ("random", "learned")


def truthy(v) -> bool:
    return v is True or str(v).strip().lower() in ("true", "1", "yes")


def _float(v, default: float = float("nan")) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


@dataclass
class GroupStats:
    family: str
    policy: str
    n: int = 0
    solved: int = 0
    validated: int = 0
    bench_failures: int = 0
    times: list[float] = field(default_factory=list)          # planner answered
    solved_times: list[float] = field(default_factory=list)
    errors: Counter = field(default_factory=Counter)            # bench failure messages
    reasons: Counter = field(default_factory=Counter)           # (stream, reason) -> count

    @property
    def success(self) -> float:
        return self.solved / self.n if self.n else float("nan")

    def time(self, stat: str, solved_only: bool = False) -> float:
        xs = self.solved_times if solved_only else self.times
        if not xs:
            return float("nan")
        if stat == "mean":
            return float(np.mean(xs))
        if stat == "median":
            return float(np.median(xs))
        if stat == "p90":
            return float(np.percentile(xs, 90))
        raise ValueError(stat)


def _order(values: Iterable[str], preferred: tuple[str, ...]) -> list[str]:
    vals = set(values)
    return [v for v in preferred if v in vals] + sorted(vals - set(preferred))


def dedupe(rows: Iterable[Mapping[str, str]]) -> list[Mapping[str, str]]:
    """One row per (scene, policy, repeat), the first written (a resumed run never writes
    a key twice; this guards against a folder assembled by hand)."""
    seen, out = set(), []
    for r in rows:
        key = (r["scene"], r["policy"], r["repeat"])
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


def group(rows: Iterable[Mapping[str, str]]) -> tuple[list[str], list[str], dict[tuple[str, str], GroupStats]]:
    """(families, policies, stats per (family, policy)), in the paper's order where known."""
    groups: dict[tuple[str, str], GroupStats] = {}
    for r in dedupe(rows):
        fam, pol = r.get("family") or "unknown", r["policy"]
        g = groups.setdefault((fam, pol), GroupStats(fam, pol))
        g.n += 1
        ok = truthy(r.get("solved"))
        g.solved += ok
        g.validated += truthy(r.get("validated"))
        if r.get("stop_reason") in BENCH_FAILURES:
            g.bench_failures += 1
            g.errors[f"{r.get('stop_reason')}: {r.get('error')}"] += 1
            continue
        t = _float(r.get("time_total_s"))
        if not np.isnan(t):
            g.times.append(t)
            if ok:
                g.solved_times.append(t)
        for stream, reasons in parse_failure(r.get("failure", "")).items():
            for reason, n in reasons.items():
                g.reasons[(stream, reason)] += n
    families = _order((f for f, _ in groups), FAMILY_ORDER)
    policies = _order((p for _, p in groups), POLICY_ORDER)
    return families, policies, groups


def _paired(rows, a: str, b: str, family: str | None, value) -> list[tuple]:
    by: dict[tuple[str, str], dict[str, object]] = defaultdict(dict)
    for r in dedupe(rows):
        if family is not None and r.get("family") != family:
            continue
        if r.get("stop_reason") in BENCH_FAILURES:
            continue
        v = value(r)
        if v is not None:
            by[(r["scene"], r["repeat"])][r["policy"]] = v
    return [(d[a], d[b]) for d in by.values() if a in d and b in d]


def paired_times(rows: Iterable[Mapping[str, str]], a: str, b: str, family: str | None = None
                 ) -> list[tuple[float, float]]:
    """(time of a, time of b) on the trials (scene, repeat) that both policies answered."""
    def t(r):
        x = _float(r.get("time_total_s"))
        return None if np.isnan(x) else x

    return _paired(rows, a, b, family, t)


def paired_success(rows: Iterable[Mapping[str, str]], a: str, b: str, family: str | None = None
                   ) -> list[tuple[bool, bool]]:
    """(a solved, b solved) on the trials both policies answered: a policy that could not
    run at all (lost trials) then shows as "no pairs", not as a 100 % drop."""
    return _paired(rows, a, b, family, lambda r: truthy(r.get("solved")))
