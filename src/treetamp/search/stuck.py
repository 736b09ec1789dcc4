"""Stuck steps: a sampled step on an object where it stands that never once got through.

`inverse-kinematics(box4 p-box4 #g #q)` fed by grasps and bases, failing on every one of
them with the arm in a table (no box to blame), says that box4 cannot be taken from p-box4,
not that the next base will do. clutter18-0-001 (bench seed) spent its 90 s on two
skeletons that both moved box4 out of a target's way: 480 IK failures against the table,
while the target's other blocker was free to move.

So a stream step with outputs whose real inputs (two or more: the object *and* where it
is) are fixed and whose other inputs are samples, that failed STUCK_AFTER times naming no
culprit and never passed, is taken as refuted for any samples (a `Refutation` whose
sampled inputs are WILDCARD). It is a soft refutation, like a test's: the branches that
count on it close and wait behind every other skeleton (mcts._close_refuted), and the
skeleton source plans without the stream's instances on those real inputs, targeted
questions included, so K* moves another blocker. Never for an object the goal names: a
target must be taken, however often it failed.
"""
from __future__ import annotations

from collections import Counter
from typing import Any, Iterable

from treetamp.search.blameplan import Refutation, stuck_pattern
from treetamp.skeleton.types import Step

# Failures (no culprit, no pass) before a step pattern counts as stuck. Successful runs
# fail one pattern at most ~30 times before the pick goes through (clutter18-0-015: box7's
# pick, freed by another placement); clutter18-0-001 failed its 80th at ~40 s.
STUCK_AFTER = 80


class StuckBook:
    """Counts, per step pattern, failures without a culprit and passes, over one search."""

    def __init__(self, goal_objects: Iterable[str] = ()) -> None:
        self._goal = frozenset(goal_objects)
        self._fails: Counter[Refutation] = Counter()
        self._passed: set[Refutation] = set()
        self.stuck: set[Refutation] = set()

    def ran(self, step: Step, failure: Any | None) -> Refutation | None:
        """Note a run of `step` (failure None: it passed); the pattern the moment it is stuck."""
        pattern = stuck_pattern(step)
        if pattern is None or pattern in self._passed or pattern in self.stuck:
            return None
        if failure is None:
            self._passed.add(pattern)
            self._fails.pop(pattern, None)
            return None
        if getattr(failure, "culprits", ()) or self._goal & set(pattern.inputs):
            return None
        self._fails[pattern] += 1
        if self._fails[pattern] < STUCK_AFTER:
            return None
        self.stuck.add(pattern)
        return pattern
