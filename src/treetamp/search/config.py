"""Every tunable constant of the extended tree search, in one place.

| field                   | default | paper (Bauer et al.)  | eTAMP (Ren et al., code)               |
|-------------------------|---------|-----------------------|----------------------------------------|
| ucb_c                   | 0.1     | sqrt(2) (eq. 1)       | 0.1  (PlannerUCT ucb_const)            |
| root_ucb_c              | 1.1     | sqrt(2)               | 1.1  (branch uct_score, m = 1.1)       |
| widening_k              | 13.5    | 13.5 (PW-LAW)         | 13.5 (visits > 13.5 * children**2)     |
| skeleton_widening       | 6.0     | -                     | 6    (root visits > 6 * n**2)          |
| reward_weight           | 0.1     | 0.1 (eq. 2)           | 0.1 (failure: 0.1 * depth / depths)    |
| success_reward          | 1.0     | r_success = 1         | 1 + action rewards                     |
| motion_cost_floor       | 1.0     | "small eps"           | -                                      |
| max_transition_tries    | 3       | unbounded             | unbounded                              |
| max_continuous_children | 40      | unbounded             | unbounded                              |
| cap_doublings           | 2       | (no cap)              | (no cap)                               |

Why these defaults:
- ucb_c = 0.1: failure rewards live in [0, 0.2) (eq. 2 with the floor below), so with
  C = sqrt(2) the exploration term is ten times any value difference and UCB degrades to
  round-robin. 0.1 is eTAMP's value and is on the scale of the rewards; the paper's sqrt(2)
  stays one argument away (`SearchConfig.paper()`).
- root_ucb_c = 1.1: DESIGN section 5 and eTAMP. Branches are few and their values are
  poorly informed early, so the root explores more than the decision nodes.
- motion_cost_floor = 1.0: the reward has a 1/motionCost term. With a tiny floor an early
  failure that moved nothing would score 0.1/eps and outrank a complete plan. Flooring at
  1 (metre + radian units, one typical base move) keeps every failure below 0.2 and every
  success above 1.1; `__post_init__` refuses floors that would break that order.
- max_transition_tries / max_continuous_children: the paper's tree never closes a
  continuous node, so an unreachable target would burn the whole time budget. With caps
  every subtree is finite and an impossible problem ends with "no plan" and its reasons.
  None lifts a cap (the paper's behaviour). A transition whose steps all report
  `Outcome.deterministic` is never retried at all (a retry could only repeat itself).
  Worst case per branch: choices x tries x children x tries ... (the pick plan with the
  defaults: 5 directions x 40 bases x 3 IK tries = 600 IK calls; grasps are deterministic).
  40, not 10: near a table edge most of the reach ring lies inside the table, so a base
  decision needs many cheap rejected seeds (~0.2 ms each) to find the few usable ones;
  with 10, 1 of 20 generated `blocked` scenes ran out of bases (seed 0, 20 scenes).
- cap_doublings = 2: when the caps made everything dead, the cap doubles (40 -> 80 -> 160)
  and the capped nodes come back to life: complete in the limit for scenes where only a
  sliver of the reach ring works (blocked-0-017: 32 of 40 random bases collide), while an
  unreachable target still ends with "no plan" after 5 x 160 cheap base rejections.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SearchConfig:
    # UCB1 exploration constant at decision nodes (CHILD-SELECT, alg. 2).
    ucb_c: float = 0.1
    # UCB1 exploration constant when the extended root picks a skeleton branch.
    root_ucb_c: float = 1.1
    # Progressive widening: a continuous decision expands while children < sqrt(visits / k).
    widening_k: float = 13.5
    # The root opens the next skeleton when its visits exceed skeleton_widening * n**2.
    skeleton_widening: float = 6.0
    # Eq. 2: r = reward_weight * (depth_end / depth_i + 1 / max(cost, floor)) + success_reward.
    reward_weight: float = 0.1
    success_reward: float = 1.0
    motion_cost_floor: float = 1.0
    # A transition node re-runs its randomised steps at most this many times in all.
    max_transition_tries: int = 3
    # A continuous decision node holds at most this many children (None: unbounded).
    max_continuous_children: int | None = 40
    # When every branch is dead and some continuous decision was closed by the cap alone,
    # double the cap and go on, at most this many times (0: stop at the first "exhausted").
    cap_doublings: int = 2
    # Open first the skeletons that act on objects a failure blamed (mcts._Skeletons).
    failure_guided: bool = True
    # Stop at the first complete plan (the paper), or keep improving until the budget ends.
    stop_at_first_plan: bool = True
    # Optional iteration cap, on top of the time budget (tests, benchmarks of equal work).
    max_iterations: int | None = None
    # How many distinct Failure records a result keeps (the counts are always complete).
    max_failure_records: int = 200

    def __post_init__(self) -> None:
        for name in ("ucb_c", "root_ucb_c", "reward_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"SearchConfig.{name} must be >= 0")
        if self.widening_k <= 0 or self.skeleton_widening <= 0:
            raise ValueError("SearchConfig.widening_k and skeleton_widening must be > 0")
        if self.success_reward <= 0:
            raise ValueError("SearchConfig.success_reward must be > 0")
        # Best failure < w * (1 + 1/floor); worst success > success + w. Success must win.
        if self.motion_cost_floor <= 0 or self.reward_weight / self.motion_cost_floor > self.success_reward:
            raise ValueError(
                "SearchConfig.motion_cost_floor must be >= reward_weight / success_reward "
                f"(here {self.reward_weight / self.success_reward:g}), otherwise a failure that "
                "moved nothing outranks a complete plan")
        if self.max_transition_tries < 1:
            raise ValueError("SearchConfig.max_transition_tries must be >= 1")
        if self.max_continuous_children is not None and self.max_continuous_children < 1:
            raise ValueError("SearchConfig.max_continuous_children must be >= 1 or None")
        if self.max_iterations is not None and self.max_iterations < 0:
            raise ValueError("SearchConfig.max_iterations must be >= 0 or None")

    @classmethod
    def paper(cls, **overrides: object) -> SearchConfig:
        """The paper's constants: C = sqrt(2) at both levels."""
        return cls(**{"ucb_c": math.sqrt(2), "root_ucb_c": math.sqrt(2), **overrides})  # type: ignore[arg-type]

    @classmethod
    def etamp(cls, **overrides: object) -> SearchConfig:
        """eTAMP's constants (its code): C = 0.1 in a branch, 1.1 at the root, no caps."""
        base = {"ucb_c": 0.1, "root_ucb_c": 1.1, "max_transition_tries": 10**9,
                "max_continuous_children": None}
        return cls(**{**base, **overrides})  # type: ignore[arg-type]
