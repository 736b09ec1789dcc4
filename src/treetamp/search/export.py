"""The search tree as plain JSON-ready data, for `treetamp tree`, reports and tests."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from treetamp.search.nodes import Node

if TYPE_CHECKING:
    from treetamp.search.mcts import SearchResult

FORMAT_VERSION = 1


def jsonable(value: Any) -> Any:
    """A JSON-friendly copy: numbers, strings, lists and dicts stay; anything else is repr()."""
    if value is None or isinstance(value, (bool, str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    return repr(value)


def node_to_dict(node: Node) -> dict[str, Any]:
    failure = None
    if node.failure is not None:
        f = node.failure
        failure = {"step": f.step, "reason": f.reason, "inputs": list(f.inputs), "detail": f.detail}
    return {
        "id": node.id,
        "parent": node.parent.id if node.parent is not None else None,
        "depth": node.depth,
        "branch_depth": node.level if node.kind != "root" else None,
        "kind": node.kind,
        "skeleton": node.branch.index if node.branch is not None else None,
        "step": node.step,
        "decision": jsonable(node.decision),
        "visits": node.visits,
        "value": jsonable(float(node.value)),
        "reward": jsonable(node.reward),
        "motion_cost": jsonable(float(node.motion_cost)),
        "alive": node.alive,
        "success": node.success,
        "failure": failure,
        "on_plan": node.on_plan,
    }


def tree_to_dict(result_or_root: SearchResult | Node) -> dict[str, Any]:
    """Every node, ordered by id (creation order); with a summary when given a SearchResult."""
    root = result_or_root if isinstance(result_or_root, Node) else result_or_root.root
    nodes = sorted(root.walk(), key=lambda n: n.id)
    out: dict[str, Any] = {"version": FORMAT_VERSION, "nodes": [node_to_dict(n) for n in nodes]}
    if not isinstance(result_or_root, Node):
        r = result_or_root
        out["summary"] = {
            "solved": r.solved,
            "stop_reason": r.stop_reason,
            "iterations": r.iterations,
            "nodes": r.nodes,
            "skeletons_opened": r.skeletons_opened,
            "value": jsonable(float(r.value)),
            "time_s": jsonable(float(r.time_s)),
            "policy": r.policy,
            "plan": [[str(a), jsonable(args)] for a, args in r.plan],
            "failures": [{"step": s, "reason": why, "count": n}
                         for (s, why), n in sorted(r.failures.items())],
        }
    return out
