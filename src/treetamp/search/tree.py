"""EXPAND-TEST (alg. 1), CHILD-SELECT (alg. 2) and the backup (eq. 4) with dead-node pruning."""
from __future__ import annotations

import math
from typing import Sequence

from treetamp.search.config import SearchConfig
from treetamp.search.nodes import Node
from treetamp.search.ucb import select_ucb


# Visits one failure naming a sample's object is worth to that sample's widening.
PRESSURE = 5


def widening_allows(children: int, visits: int, k: float) -> bool:
    """Progressive widening: room for another child while children < sqrt(visits / k)."""
    return children < math.sqrt(visits / k)


def can_expand(node: Node, config: SearchConfig) -> bool:
    """Could this node ever add another child? (Whether it should now is `expand_test`.)"""
    seg = node.segment
    if seg is None:
        return False  # root and skeleton nodes are handled by the search loop; terminals never
    if node.exhausted:
        return False  # the policy declined to propose more, or a retry would repeat itself
    n = len(node.children)
    if seg.kind == "transition":
        return n < config.max_transition_tries
    assert seg.decision is not None
    if seg.decision.kind == "discrete":
        # One child per choice, so "some choice untried" is a count.
        choices = node.decision_choices()
        return choices is None or n < len(choices)
    cap = config.max_continuous_children
    return cap is None or n < cap


def expand_test(node: Node, config: SearchConfig) -> bool:
    """Alg. 1: should this visit add a child (True) or select an existing one (False)?"""
    if not can_expand(node, config):
        return False
    seg = node.segment
    assert seg is not None
    no_alive_child = not any(c.alive for c in node.children)
    if seg.kind == "transition":
        # Retry the randomised computation only when what it produced led nowhere.
        return no_alive_child
    assert seg.decision is not None
    if seg.decision.kind == "discrete":
        if node.deferred or not node.children:
            return no_alive_child
        # Another choice only for a failure this choice could have caused: one before the
        # next decision of the same stream. A sorting branch's failure at its 17th box
        # otherwise made every earlier box's grasp-direction node, each with untried
        # choices, rebuild the whole chain below it (98-112 new nodes per iteration).
        return no_alive_child or _local(node)
    # A failure further down that named what this sample put in place (search/expand.py
    # `_press`) counts as PRESSURE visits.
    return no_alive_child or widening_allows(len(node.children), node.visits + PRESSURE * node.pressure,
                                             config.widening_k)


def _local(node: Node) -> bool:
    """Did the last descent through `node` end before its horizon (nodes.Branch.horizons)?"""
    end = node.last_end
    return end is None or end < node.branch.horizons[node.level]


def least_visited(children: Sequence[Node]) -> Node:
    """The least-visited child; ties go to the earliest one."""
    return min(children, key=lambda c: c.visits)


def child_select(node: Node, config: SearchConfig) -> Node | None:
    """Alg. 2: UCB1 among alive children at a decision node, least-visited alive elsewhere.

    Dead children are never candidates. None when no child is alive.
    """
    alive = node.alive_children()
    if not alive:
        return None
    if node.kind == "decision":
        return select_ucb(alive, node.visits, config.ucb_c)
    return least_visited(alive)


def refresh(node: Node, config: SearchConfig) -> None:
    """Recompute one non-root node from its children: max backup (eq. 4) and liveness."""
    if node.is_terminal:
        node.value = node.reward if node.reward is not None else 0.0
        node.alive = False  # a terminal has nothing more to give, success or not
        return
    if node.children:
        node.value = max(c.value for c in node.children)
    node.alive = can_expand(node, config) or any(c.alive for c in node.children)


def backup(path: Sequence[Node], config: SearchConfig) -> None:
    """Back the iteration's reward up its path, deepest first (only these nodes changed)."""
    end = path[-1].level if path and path[-1].is_terminal else None
    for node in reversed(path):
        node.last_end = end
        if node.kind != "root":
            refresh(node, config)
