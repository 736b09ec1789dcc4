"""UCB1 scores, eq. 2's reward, and the config's guard on the motion-cost floor."""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import pytest

from treetamp.search import SearchConfig, reward, select_ucb, ucb_score


@dataclass
class Arm:
    value: float
    visits: int


def test_ucb_score_by_hand():
    # 0.5 + 0.1 * sqrt(ln 13 / 10)
    assert ucb_score(0.5, 10, 13, 0.1) == pytest.approx(0.5 + 0.1 * 0.50647, abs=1e-5)
    assert ucb_score(0.4, 2, 13, math.sqrt(2)) == pytest.approx(0.4 + 1.41421 * 1.13253, abs=1e-4)
    assert ucb_score(0.3, 0, 13, 0.1) == math.inf


def test_ucb_picks_the_right_child_for_each_c():
    arms = [Arm(0.5, 10), Arm(0.4, 2), Arm(0.1, 1)]
    # C = 0.1: 0.5507, 0.5133, 0.2602 -> exploit the first.
    assert select_ucb(arms, 13, 0.1) is arms[0]
    # C = sqrt(2): 1.2163, 2.0017, 2.3650 -> explore the least-visited.
    assert select_ucb(arms, 13, math.sqrt(2)) is arms[2]
    # C = 0.5: 0.7532, 0.9663, 0.9008 -> the middle one.
    assert select_ucb(arms, 13, 0.5) is arms[1]


def test_ucb_ties_go_to_the_first_child_and_is_argmax_not_argmin():
    arms = [Arm(0.2, 3), Arm(0.2, 3), Arm(0.9, 3)]
    assert select_ucb(arms, 9, 0.1) is arms[2]
    assert select_ucb(arms[:2], 9, 0.1) is arms[0]


def test_reward_matches_equation_2():
    cfg = SearchConfig()
    # failure after 3 of 6 depths, 2.5 of motion: 0.1 * (3/6 + 1/2.5)
    assert reward(3, 6, 2.5, False, cfg) == pytest.approx(0.09)
    # success, 4.0 of motion: 0.1 * (1 + 0.25) + 1
    assert reward(6, 6, 4.0, True, cfg) == pytest.approx(1.125)
    # no motion yet: the floor (1.0) stands in for motionCost_end
    assert reward(0, 4, 0.0, False, cfg) == pytest.approx(0.1)
    assert reward(1, 4, 0.3, False, cfg) == pytest.approx(0.1 * (0.25 + 1.0))
    # custom constants flow through
    cfg2 = SearchConfig(reward_weight=0.2, success_reward=2.0, motion_cost_floor=0.5)
    assert reward(2, 4, 0.1, True, cfg2) == pytest.approx(0.2 * (0.5 + 2.0) + 2.0)


@pytest.mark.parametrize("cfg", [SearchConfig(), SearchConfig.paper(),
                                 SearchConfig(motion_cost_floor=0.1)])
def test_a_success_always_outranks_any_failure(cfg):
    costs = [0.0, 1e-9, 0.05, 0.1, 0.5, 1.0, 3.0, 1e3, 1e12]
    for total in (1, 2, 5, 12):
        best_failure = max(reward(d, total, c, False, cfg)
                           for d, c in itertools.product(range(total), costs))
        worst_success = min(reward(total, total, c, True, cfg) for c in costs)
        assert worst_success > best_failure


def test_config_refuses_a_floor_that_lets_failures_win():
    with pytest.raises(ValueError, match="motion_cost_floor"):
        SearchConfig(motion_cost_floor=1e-3)
    with pytest.raises(ValueError):
        SearchConfig(max_transition_tries=0)


def test_paper_and_etamp_constants_are_selectable():
    assert SearchConfig.paper().ucb_c == pytest.approx(math.sqrt(2))
    assert SearchConfig.paper().root_ucb_c == pytest.approx(math.sqrt(2))
    e = SearchConfig.etamp()
    assert (e.ucb_c, e.root_ucb_c, e.widening_k, e.skeleton_widening) == (0.1, 1.1, 13.5, 6.0)
    assert e.max_continuous_children is None


def test_search_imports_no_simulator_network_or_world_code():
    import subprocess
    import sys
    code = ("import sys, treetamp.search; bad = [m for m in sys.modules if m.split('.')[0] in "
            "('pybullet', 'torch', 'onnxruntime') or m.startswith(('treetamp.world', "
            "'treetamp.streams', 'treetamp.heuristics'))]; print(bad); sys.exit(bool(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
