"""Tree pictures: the tree of a real solve drawn to PNG and SVG, capping, bad input."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image

from treetamp.errors import InputError
from treetamp.planner import solve
from treetamp.viz.tree_plot import check_tree, draw_tree, layout, load_tree, select


@pytest.fixture(scope="module")
def tree():
    r = solve("blocked-demo", policy="random", seed=0, time_limit=60, keep_tree=True)  # failures to draw
    assert r.solved and r.tree is not None
    return json.loads(json.dumps(r.tree))        # exactly what `solve --tree FILE` writes


def _colour_pixels(img: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> int:
    return int(np.all(np.abs(img[:, :, :3].astype(int) - rgb) < tol, axis=2).sum())


def test_png_of_a_real_tree_shows_plan_and_failures(tree, tmp_path):
    out = tmp_path / "tree.png"
    info = draw_tree(tree, out)
    assert info["drawn"] == info["nodes"] == len(tree["nodes"])
    im = Image.open(out)
    assert im.format == "PNG"
    w, h = im.size
    assert 700 <= w <= 7000 and 400 <= h <= 3500
    px = np.asarray(im.convert("RGB"))
    assert _colour_pixels(px, (0x1F, 0x9D, 0x3A)) > 200      # the chosen path, thick green
    assert _colour_pixels(px, (0xC6, 0x28, 0x28)) > 200      # failed terminals, red
    assert 10_000 < out.stat().st_size < 2_000_000


def test_svg_by_extension(tree, tmp_path):
    out = tmp_path / "tree.svg"
    draw_tree(tree, out)
    root = ET.parse(out).getroot()
    assert root.tag.endswith("svg")
    text = out.read_text()
    assert "skeleton 0" in text and "plan" in text


def test_layout_puts_parents_over_children_and_depth_down(tree):
    root = select(tree)
    leaves, levels = layout(root)
    assert levels == max(n["depth"] for n in tree["nodes"]) + 1
    stack = [root]
    while stack:
        n = stack.pop()
        for c in n.children:
            assert c.y == n.y - 1
        if n.children:
            assert min(c.x for c in n.children) <= n.x <= max(c.x for c in n.children)
        stack += n.children


def _big_tree(width: int = 40) -> dict:
    """root -> skeleton -> decision -> `width` dead terminals, plus one successful path."""
    nodes = [{"id": 0, "parent": None, "depth": 0, "kind": "root", "visits": width + 1, "value": 1.0,
              "alive": True, "on_plan": True},
             {"id": 1, "parent": 0, "depth": 1, "kind": "skeleton", "skeleton": 0, "visits": width + 1,
              "value": 1.0, "alive": True, "on_plan": True, "step": "(pick a)"},
             {"id": 2, "parent": 1, "depth": 2, "kind": "decision", "visits": width + 1, "value": 1.0,
              "alive": True, "on_plan": True, "step": "sample-base-position(a) -> (#q0)"}]
    for i in range(width):
        nodes.append({"id": 3 + i, "parent": 2, "depth": 3, "kind": "terminal", "visits": 1,
                      "value": 0.1, "alive": False, "decision": [0.1, 0.2, 0.3],
                      "failure": {"step": "inverse-kinematics", "reason": "ik-unreachable"}})
    nodes.append({"id": 3 + width, "parent": 2, "depth": 3, "kind": "terminal", "visits": 1,
                  "value": 1.0, "alive": False, "success": True, "on_plan": True, "decision": [0.5, 0.5, 0.5]})
    return {"version": 1, "nodes": nodes}


def test_large_trees_are_capped_with_summaries(tmp_path):
    big = _big_tree(40)
    root = select(big, max_nodes=10)
    drawn = []
    stack = [root]
    while stack:
        n = stack.pop()
        drawn.append(n)
        stack += n.children
    real = [n for n in drawn if n.summary is None]
    summaries = [n for n in drawn if n.summary is not None]
    assert len(real) == 10 and len(summaries) == 1
    hidden, reasons = summaries[0].summary
    assert hidden == len(big["nodes"]) - len(real)
    assert reasons["IK: ik-unreachable"] == hidden
    assert any(n.data.get("success") for n in real)          # the plan always stays
    info = draw_tree(big, tmp_path / "big.png", max_nodes=10)
    assert info["drawn"] == 11 and Image.open(tmp_path / "big.png").size[0] > 500


def test_bad_tree_input_names_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not JSON") as e:
        load_tree(bad)
    assert e.value.file == str(bad)
    bad.write_text(json.dumps({"nodes": []}))
    with pytest.raises(InputError, match="search tree"):
        load_tree(bad)
    with pytest.raises(InputError, match="cannot read"):
        load_tree(tmp_path / "missing.json")
    with pytest.raises(InputError, match="lacks"):
        check_tree({"nodes": [{"id": 0}]})
    two_roots = _big_tree(1)
    two_roots["nodes"][1]["parent"] = None
    with pytest.raises(InputError, match="exactly one root"):
        check_tree(two_roots)
    with pytest.raises(InputError, match=r"\.png or \.svg"):
        draw_tree(_big_tree(1), tmp_path / "x.jpg")


def test_skeleton_branches_are_labelled_with_their_actions_and_kept_apart(tmp_path):
    from treetamp.viz.tree_plot import SKELETON_ROOM, _node_label, skeleton_actions

    steps = ["(move-free-base q0 #q0 #t0) (pick box0 p-box0 #g0 #q0 #a0 #t1)",
             "(move-free-base q0 #q0 #t0) (pick box1 p-box1 #g0 #q0 #a0 #t1) "
             "(move-free-base #q0 #q1 #t2) (place box1 #p0 #g0 #q1 #a1 #t3) "
             "(move-free-base #q1 #q2 #t4) (pick box0 p-box0 #g1 #q2 #a2 #t5)"] * 2
    assert skeleton_actions(steps[0]) == ["pick box0"]
    assert skeleton_actions(steps[1]) == ["pick box1", "place box1", "pick box0"]
    nodes = [{"id": 0, "parent": None, "depth": 0, "kind": "root", "visits": 3, "value": 1.0,
              "alive": True, "on_plan": True}]
    for k, st in enumerate(steps):
        nodes.append({"id": 1 + k, "parent": 0, "depth": 1, "kind": "skeleton", "skeleton": k,
                      "visits": 1, "value": 0.5, "alive": True, "on_plan": k == 2, "step": st})
        nodes.append({"id": 10 + k, "parent": 1 + k, "depth": 2, "kind": "terminal", "visits": 1,
                      "value": 0.1, "alive": False, "success": k == 2, "on_plan": k == 2,
                      "failure": None if k == 2 else {"step": "sample-grasp", "reason": "grasp-infeasible"}})
    tree = {"version": 1, "nodes": nodes}
    label = _node_label(nodes[3])
    assert "pick box1, place box1,\npick box0" in label and "move-free-base" not in label
    root = select(tree)
    leaves, _ = layout(root)
    xs = [c.x for c in root.children]
    assert all(b - a >= SKELETON_ROOM - 1e-9 for a, b in zip(xs, xs[1:]))
    assert leaves >= xs[-1] + SKELETON_ROOM - 1e-9
    out = tmp_path / "skel.svg"
    draw_tree(tree, out)
    assert "pick box1, place box1," in out.read_text()
