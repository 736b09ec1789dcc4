"""The reward of a terminal node, paper eq. 2."""
from __future__ import annotations

from treetamp.search.config import SearchConfig


def reward(depth_end: int, depth_total: int, motion_cost: float, success: bool,
           config: SearchConfig) -> float:
    """r = w * (depth_end / depth_i + 1 / max(motionCost_end, floor)) + r_success.

    `depth_end` counts the branch depths completed (a failure in depth d scores d, a success
    scores depth_total); a branch with no depths at all counts as fully done.
    """
    progress = depth_end / depth_total if depth_total > 0 else 1.0
    cost_term = 1.0 / max(motion_cost, config.motion_cost_floor)
    return config.reward_weight * (progress + cost_term) + (config.success_reward if success else 0.0)
