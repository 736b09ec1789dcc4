"""The search tree of a solve as a picture, in the spirit of the paper's figure 2.

Input: the JSON that `treetamp solve --tree FILE` writes (search/export.py, version 1):
nodes with id, parent, depth, kind (root, skeleton, decision, transition, terminal),
decision (the choice on the edge INTO the node), visits, value, alive, success, failure
and on_plan.

Layout: depth runs down the page; leaves sit on a line left to right in creation order and
every parent is centred over its children (a layered tidy tree). A skeleton branch is
labelled with its actions, motions left out ("pick box1, place box1, pick box0"), and
keeps room to its right for that label so sibling skeletons never overprint. The plan's path is drawn
thick and green; dead nodes are faded; failed terminals are red crosses labelled with the
stream and reason; a successful terminal is a green star.

Large trees: at most `max_nodes` nodes are drawn (more only if the plan's path is longer).
The root and the plan's path are always kept; then the plan nodes' other children (the
alternatives the search weighed), then the most-visited nodes whose parent is drawn. The
children left out under a drawn node become one grey summary leaf ("+N nodes") with the
failure reasons found in those subtrees, so nothing disappears without a trace.
"""
from __future__ import annotations

import heapq
import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from treetamp.errors import InputError

REQUIRED = ("id", "parent", "depth", "kind", "visits", "value", "alive")
KINDS = ("root", "skeleton", "decision", "transition", "terminal")
STYLE = {  # kind -> (marker, colour, size)
    "root": ("s", "#222222", 110),
    "skeleton": ("s", "#7b4fa8", 90),
    "decision": ("D", "#2f6db3", 60),
    "transition": ("o", "#3a9bd5", 40),
}
PLAN = "#1f9d3a"
FAIL = "#c62828"
SUMMARY = "#9e9e9e"
SKELETON_ROOM = 1.7        # leaves' widths kept right of a skeleton node for its label
ACTIONS_PER_LINE = 2
MOTIONS = ("move-free-base", "move-free-arm", "move", "move-base", "move-arm")


@dataclass
class DrawNode:
    id: int | str
    data: dict[str, Any]
    children: list["DrawNode"] = field(default_factory=list)
    summary: tuple[int, Counter] | None = None      # (hidden nodes, failure reasons) for "+N"
    x: float = 0.0
    y: float = 0.0


def load_tree(path: str | Path) -> dict[str, Any]:
    """Read and check a tree JSON file; InputError naming the file for anything unusable."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise InputError(f"cannot read tree file: {e.strerror}", str(path)) from None
    try:
        tree = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"not JSON: {e.msg}", str(path), e.lineno, e.colno) from None
    check_tree(tree, str(path))
    return tree


def check_tree(tree: Any, file: str = "<tree>") -> None:
    if not isinstance(tree, dict) or not isinstance(tree.get("nodes"), list) or not tree["nodes"]:
        raise InputError("expected a search tree: an object with a non-empty \"nodes\" list, as "
                         "written by `treetamp solve SCENE --tree FILE`", file)
    ids = set()
    for i, n in enumerate(tree["nodes"]):
        missing = [k for k in REQUIRED if not isinstance(n, dict) or k not in n]
        if missing:
            raise InputError(f"node {i} lacks {', '.join(missing)}", file)
        if n["kind"] not in KINDS:
            raise InputError(f"node {n['id']} has unknown kind {n['kind']!r}; expected one of "
                             f"{', '.join(KINDS)}", file)
        ids.add(n["id"])
    roots = [n for n in tree["nodes"] if n["parent"] is None]
    if len(roots) != 1:
        raise InputError(f"expected exactly one root node (parent null), found {len(roots)}", file)
    orphans = [n["id"] for n in tree["nodes"] if n["parent"] is not None and n["parent"] not in ids]
    if orphans:
        raise InputError(f"node {orphans[0]} names a parent that is not in the file", file)


def _failures_below(node_id, kids: dict, by_id: dict) -> tuple[int, Counter]:
    count, reasons, stack = 0, Counter(), [node_id]
    while stack:
        n = by_id[stack.pop()]
        count += 1
        if n.get("failure"):
            reasons[_reason(n["failure"])] += 1
        stack += kids.get(n["id"], [])
    return count, reasons


def _reason(f: dict) -> str:
    return f"{_short_step(f.get('step', '?'))}: {f.get('reason', '?')}"


def _short_step(step: str) -> str:
    return {"sample-grasp-direction": "direction", "sample-grasp": "grasp",
            "sample-base-position": "base", "plan-free-motion": "base motion",
            "inverse-kinematics": "IK", "move-free-arm": "arm motion"}.get(step, step)


def select(tree: dict[str, Any], max_nodes: int = 120) -> DrawNode:
    """The nodes to draw as a DrawNode tree, with summaries in place of what is left out."""
    nodes = tree["nodes"]
    by_id = {n["id"]: n for n in nodes}
    kids: dict[Any, list] = {}
    for n in nodes:
        if n["parent"] is not None:
            kids.setdefault(n["parent"], []).append(n["id"])
    for v in kids.values():
        v.sort(key=lambda i: (str(type(i)), i))
    root = next(n for n in nodes if n["parent"] is None)
    keep = {root["id"]} | {n["id"] for n in nodes if n.get("on_plan")}

    def rank(c) -> tuple:
        # The plan's siblings first (the alternatives the search weighed), then by visits.
        return (0 if by_id[by_id[c]["parent"]].get("on_plan") else 1, -by_id[c]["visits"], str(c), c)

    frontier = [rank(c) for k in keep for c in kids.get(k, []) if c not in keep]
    heapq.heapify(frontier)
    while frontier and len(keep) < max_nodes:
        c = heapq.heappop(frontier)[-1]
        if c in keep:
            continue
        keep.add(c)
        for g in kids.get(c, []):
            heapq.heappush(frontier, rank(g))

    def build(i) -> DrawNode:
        d = DrawNode(i, by_id[i])
        hidden = [c for c in kids.get(i, []) if c not in keep]
        d.children = [build(c) for c in kids.get(i, []) if c in keep]
        if hidden:
            total, reasons = 0, Counter()
            for h in hidden:
                c, r = _failures_below(h, kids, by_id)
                total, reasons = total + c, reasons + r
            d.children.append(DrawNode(f"+{i}", {"kind": "summary"}, summary=(total, reasons)))
        return d

    return build(root["id"])


def layout(root: DrawNode) -> tuple[int, int]:
    """Tidy layered positions in place; returns (leaf columns, depth levels).

    A skeleton with several siblings keeps SKELETON_ROOM columns right of itself for its
    label (the next branch starts after that), so the columns can exceed the leaves."""
    next_x = [0.0]
    deepest = [0]

    def place(n: DrawNode, level: int, crowded: bool) -> None:
        n.y = -level
        deepest[0] = max(deepest[0], level)
        if not n.children:
            n.x = next_x[0]
            next_x[0] += 1.0
        else:
            for c in n.children:
                place(c, level + 1, len(n.children) > 1)
            n.x = (n.children[0].x + n.children[-1].x) / 2
        if crowded and n.data.get("kind") == "skeleton":
            next_x[0] = max(next_x[0], n.x + SKELETON_ROOM)

    place(root, 0, False)
    return int(round(next_x[0] + 0.49)), deepest[0] + 1


def _walk(n: DrawNode):
    yield n
    for c in n.children:
        yield from _walk(c)


def _fmt_decision(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
        return "(" + ",".join(f"{x:.2f}" for x in v) + ")"
    return str(v)


def _node_label(d: dict) -> str:
    kind = d["kind"]
    if kind == "root":
        return f"root\nn={d['visits']}"
    if kind == "skeleton":
        acts = skeleton_actions(str(d.get("step") or ""))
        lines = [", ".join(acts[i:i + ACTIONS_PER_LINE]) for i in range(0, len(acts), ACTIONS_PER_LINE)]
        body = ",\n".join(lines) if lines else "(no actions)"
        return f"skeleton {d.get('skeleton')}\n{body}\nn={d['visits']} v={float(d['value']):.2f}"
    if kind == "decision":
        stream = str(d.get("step") or "").split("(")[0]
        return f"{_short_step(stream)}?\nn={d['visits']} v={float(d['value']):.2f}"
    return f"n={d['visits']} v={float(d['value']):.2f}"


def skeleton_actions(step: str) -> list[str]:
    """A skeleton's actions for its label, motions left out, each with its object:
    "(move-free-base q0 #q0 #t0) (pick box1 p-box1 ...)" -> ["pick box1"]."""
    out = []
    for a in step.split(")"):
        words = a.replace("(", " ").split()
        if not words or words[0] in MOTIONS:
            continue
        out.append(f"{words[0]} {words[1]}" if len(words) > 1 else words[0])
    return out


def _title(tree: dict, drawn: int) -> str:
    s = tree.get("summary") or {}
    total = len(tree["nodes"])
    head = ("solved" if s.get("solved") else f"no plan ({s.get('stop_reason', '?')})") if s else "search tree"
    bits = [head]
    if "iterations" in s:
        bits.append(f"{s['iterations']} iterations")
    bits.append(f"{total} nodes" + (f" ({drawn} drawn)" if drawn < total else ""))
    if "skeletons_opened" in s:
        bits.append(f"{s['skeletons_opened']} skeleton(s) opened")
    return ", ".join(bits)


def draw_tree(tree: dict[str, Any], out: str | Path, max_nodes: int = 120, dpi: int = 110) -> dict:
    """Draw the tree to a .png or .svg (by extension); returns counts of what was drawn."""
    ext = Path(out).suffix.lower()
    if ext not in (".png", ".svg"):
        raise InputError(f"the tree picture is written as .png or .svg, not {ext or 'no extension'!r}", str(out))
    import matplotlib

    matplotlib.use("Agg")                     # no display needed; never opens a window
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    root = select(tree, max_nodes)
    leaves, levels = layout(root)
    drawn = list(_walk(root))
    width = min(60.0, max(7.0, 1.05 * leaves + 1.5))
    height = min(30.0, (1.25 if levels <= 12 else 0.95) * levels + 1.6)
    fig, ax = plt.subplots(figsize=(width, height))
    small = 6.5 if leaves > 25 else 7.5
    # Leaf labels (failure reasons, summaries) run down the page when the tree is wide, or
    # when two of them sit side by side on one level.
    texts = sorted((n.y, n.x) for n in drawn if n.summary is not None
                   or (n.data.get("kind") == "terminal" and not n.data.get("success")))
    vertical = leaves > 14 or any(a[0] == b[0] and b[1] - a[1] < 1.6 for a, b in zip(texts, texts[1:]))
    # Off the plan, a transition among several siblings goes unlabelled (the labels would
    # run into each other); the decision on its edge still says what it was.
    quiet = {id(c) for n in drawn if len(n.children) > 2 for c in n.children
             if c.data.get("kind") == "transition" and not c.data.get("on_plan")}

    for n in drawn:                           # edges first, so nodes sit on top
        for c in n.children:
            on = bool(n.data.get("on_plan")) and bool(c.data.get("on_plan"))
            alive = c.data.get("alive", True) and c.summary is None
            ax.plot([n.x, c.x], [n.y, c.y], color=PLAN if on else "#888888",
                    lw=2.8 if on else 0.9, alpha=1.0 if on or alive else 0.45, zorder=1,
                    ls=":" if c.summary else "-")
            label = _fmt_decision(c.data.get("decision"))
            if label:
                # Nearer the child than the parent, so siblings' labels spread out with their
                # edges; long labels in a crowded tree are turned, and kept off the child's label.
                # On a straight-down edge the label sits left of the edge (the child's own
                # label is on the right).
                style = dict(fontsize=small, color="#0b5e1f" if on else "#333333", zorder=3,
                             weight="bold" if on else "normal",
                             bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85))
                if abs(c.x - n.x) < 1e-9:
                    ax.text(n.x - 0.08, (n.y + c.y) / 2, label, ha="right", va="center", **style)
                    continue
                turned = vertical and len(label) > 4
                t = 0.55 if turned else 0.7
                ax.text(n.x + t * (c.x - n.x), n.y + t * (c.y - n.y), label, ha="center",
                        va="center", rotation=60 if turned else 0, **style)

    for n in drawn:
        d = n.data
        if n.summary is not None:
            count, reasons = n.summary
            text = f"+{count} node{'s' if count != 1 else ''}"
            text += "".join(f"\n{r} ×{k}" for r, k in reasons.most_common(3))
            ax.scatter([n.x], [n.y], marker="o", s=40, c=SUMMARY, zorder=2)
            ax.text(n.x, n.y - 0.12, text, fontsize=small - 0.5, ha="center", va="top", color="#555555",
                    rotation=90 if vertical else 0)
            continue
        on, alive = bool(d.get("on_plan")), bool(d.get("alive"))
        if d["kind"] == "terminal":
            if d.get("success"):
                ax.scatter([n.x], [n.y], marker="*", s=260, c=PLAN, edgecolors="black", zorder=4)
                ax.text(n.x, n.y - 0.15, f"plan\nr={float(d.get('reward') or d['value']):.2f}",
                        fontsize=small, ha="center", va="top", color=PLAN, weight="bold")
            else:
                ax.scatter([n.x], [n.y], marker="X", s=70, c=FAIL, zorder=4)
                why = _reason(d["failure"]) if d.get("failure") else "failed"
                ax.text(n.x, n.y - 0.12, why, fontsize=small, ha="center", va="top", color=FAIL,
                        rotation=90 if vertical else 0)
            continue
        marker, colour, size = STYLE[d["kind"]]
        if id(n) in quiet:
            ax.scatter([n.x], [n.y], marker=marker, s=size, c=colour if alive else "#cfcfcf",
                       edgecolors="black" if alive else "#999999", linewidths=0.6, zorder=4)
            continue
        ax.scatter([n.x], [n.y], marker=marker, s=size * (1.4 if on else 1.0),
                   c=colour if alive or on else "#cfcfcf",
                   edgecolors=PLAN if on else ("black" if alive else "#999999"),
                   linewidths=2.0 if on else 0.6, zorder=4)
        ax.text(n.x + 0.14, n.y + 0.08, _node_label(d), fontsize=small, ha="left", va="bottom",
                color="black" if alive or on else "#8a8a8a", zorder=5,
                bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))

    fails = (tree.get("summary") or {}).get("failures")
    if fails is None:
        c = Counter(_reason(n["failure"]) for n in tree["nodes"] if n.get("failure"))
        fails = [{"step": r, "reason": "", "count": k} for r, k in c.items()]
    else:
        fails = [{"step": f"{_short_step(f['step'])}: {f['reason']}", "reason": "", "count": f["count"]}
                 for f in fails]
    if fails:
        lines = [f"{f['step']} ×{f['count']}" for f in sorted(fails, key=lambda f: -f["count"])[:8]]
        ax.text(0.995, 0.995, "failures\n" + "\n".join(lines), transform=ax.transAxes, ha="right",
                va="top", fontsize=small, family="monospace",
                bbox=dict(boxstyle="round", fc="#fff5f5", ec=FAIL, alpha=0.9))
    legend = [Line2D([], [], marker=STYLE[k][0], ls="", color=STYLE[k][1], label=k)
              for k in ("root", "skeleton", "decision", "transition")]
    legend += [Line2D([], [], marker="X", ls="", color=FAIL, label="failed"),
               Line2D([], [], marker="*", ls="", color=PLAN, markersize=12, label="plan found"),
               Line2D([], [], color=PLAN, lw=2.8, label="chosen path"),
               Line2D([], [], marker="o", ls="", color="#cfcfcf", markeredgecolor="#999999", label="dead")]
    ax.legend(handles=legend, loc="upper left", fontsize=small, frameon=True, ncol=2)
    ax.set_title(_title(tree, len(drawn)), fontsize=10)
    ax.set_xlim(-0.8, max(leaves - 0.2, 1.0))
    ax.set_ylim(-levels + 0.2 - (1.1 if vertical else 0.5), 0.9)
    ax.axis("off")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, format=ext[1:])
    plt.close(fig)
    return {"nodes": len(tree["nodes"]), "drawn": len(drawn), "leaves": leaves, "levels": levels}
