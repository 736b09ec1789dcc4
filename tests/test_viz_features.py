"""`treetamp features`: the learned policy's view of a real scene, drawn with its outputs."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
from PIL import Image

from treetamp.viz.features_plot import target_view


def test_view_of_a_known_scene():
    view = target_view("blocked-demo")
    assert view["target"] == "box1" and view["images"].shape == (2, 48, 48)
    fine = view["images"][0]
    assert abs(float(fine[24, 24]) - 0.12) < 0.03     # the target's own top, at the centre
    assert set(view["probs"]) == {"+z", "+x", "-x", "+y", "-y"}
    assert all(0.0 <= p <= 1.0 for p in view["probs"].values())


def test_features_command_writes_the_picture(tmp_path):
    out = tmp_path / "f.png"
    run = subprocess.run([sys.executable, "-m", "treetamp.cli", "features", "open-demo", "--out", str(out)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    probs = [float(x) for x in re.findall(r"[+-][xyz] (\d\.\d\d)", run.stdout)]
    assert len(probs) == 5
    im = Image.open(out)
    assert im.format == "PNG" and im.size == (1200, 400)
    px = np.asarray(im.convert("RGB")).astype(int)
    assert px.std() > 20                                  # a drawn figure, not a blank canvas
    bad = subprocess.run([sys.executable, "-m", "treetamp.cli", "features", "open-demo", "--out",
                          str(out), "--target", "nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and "no box 'nope'" in bad.stderr and "Traceback" not in bad.stderr
