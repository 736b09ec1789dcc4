"""The object-centred height maps: a known scene, the frame convention, rotations, cost."""
import math
import time

import numpy as np
import pytest

from treetamp.heuristics import features as F
from treetamp.world.scenario import Box, Obstacle, SceneSpec, Table
from treetamp.world.types import DIRECTIONS


def _scene(yaw: float, turn: float = 0.0) -> SceneSpec:
    """box0 at (0.3, 0.1) with yaw; a 30 cm post 12 cm along its +x, a 20 cm one 16 cm along +y.
    `turn` rotates the markers about the box (the scene seen after a quarter turn)."""
    c, s = math.cos(yaw + turn), math.sin(yaw + turn)

    def at(a, b, rot=0.0):
        return (0.3 + c * a - s * b, 0.1 + s * a + c * b, yaw + turn + rot)

    return SceneSpec("t", "t", (-2.0, 0.0, 0.0), (Table("table1", (0.0, 0.0), (1.2, 1.0, 0.7)),),
                     (Obstacle("wx", "table1", at(0.12, 0.0), (0.02, 0.1, 0.3)),
                      Obstacle("wy", "table1", at(0.0, 0.16), (0.1, 0.02, 0.2))),
                     (Box("box0", "table1", (0.3, 0.1, yaw), (0.05, 0.05, 0.12)),), "(Holding box0)")


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
def test_known_scene_image(yaw):
    with F.SceneRenderer(_scene(yaw)) as r:
        img = r.height_maps("box0")
    assert img.shape == (2, F.RES, F.RES) and img.dtype == np.float32
    fine, coarse = img
    mid = F.RES // 2
    assert np.allclose(fine[mid - 1:mid + 1, mid - 1:mid + 1], 0.12, atol=0.005)      # the box's top
    px = F.FINE_WINDOW / F.RES
    # the +x post (2 cm thick, 30 cm tall) at u = +12 cm, v = 0
    u, v = np.argwhere(np.abs(fine - 0.3) < 0.01).mean(0)
    assert abs((u + 0.5 - mid) * px - 0.12) < 0.012 and abs((v + 0.5 - mid) * px) < 0.012
    u, v = np.argwhere(np.abs(fine - 0.2) < 0.01).mean(0)
    assert abs((u + 0.5 - mid) * px) < 0.012 and abs((v + 0.5 - mid) * px - 0.16) < 0.012
    # the table top is at 0, the floor at -0.7 (the coarse map sees both)
    assert (np.abs(fine) < 1e-3).mean() > 0.5
    assert np.isclose(coarse.min(), -0.7, atol=1e-3) and np.isclose(coarse[0, 0], -0.7, atol=1e-3)


def test_quarter_turn_is_rot90():
    with F.SceneRenderer(_scene(0.3)) as a, F.SceneRenderer(_scene(0.3, math.pi / 2)) as b:
        ia, ib = a.height_maps("box0"), b.height_maps("box0")
    # Only the markers turned (the table did not), so compare the fine map near the box.
    sl = slice(F.RES // 2 - 20, F.RES // 2 + 20)
    miss = [(np.abs(np.rot90(ia[0], k)[sl, sl] - ib[0][sl, sl]) > 0.02).mean() for k in range(4)]
    # k = 1 matches up to the rasterised edges of the (unaligned) posts; other turns do not
    assert miss[1] < 0.035 and miss[1] < 0.5 * min(miss[0], miss[2], miss[3])


def test_direction_permutation():
    names = [str(d) for d in DIRECTIONS]
    perm = F.rotate_direction_index(1)
    assert {names[i]: names[perm[i]] for i in range(5)} == {"+z": "+z", "+x": "+y", "+y": "-x",
                                                           "-x": "-y", "-y": "+x"}
    lab = np.array([1, 2, 3, 4, 5])
    assert np.array_equal(F.rotate_labels(F.rotate_labels(lab, 1), 3), lab)
    assert F.rotate_labels(lab, 1)[DIRECTIONS.index(DIRECTIONS[3])] == 2     # new +y = old +x
    sc = F.target_scalars((0.05, 0.09, 0.12), 0.7)
    assert sc[4:9].tolist() == [1.0, 0.0, 0.0, 1.0, 1.0]   # fingers cannot close across 9 cm
    assert F.rotate_scalars(sc, 1)[:2].tolist() == pytest.approx([0.09, 0.05])


def test_base_features_turn_with_the_scene():
    coarse = np.full((F.RES, F.RES), -0.7, np.float32)
    sc = F.target_scalars((0.05, 0.05, 0.12), 0.7)
    base = np.array([[0.6, 0.1, 3.0], [-0.2, 0.7, -1.2]])
    tcp = np.array([0.005, 0.0, 0.045])
    f0 = F.base_features(coarse, sc, tcp, base)
    turned = np.stack([-base[:, 1], base[:, 0], base[:, 2] + math.pi / 2], 1)
    tcp_t = np.array([-tcp[1], tcp[0], tcp[2]])
    f1 = F.base_features(coarse, sc, tcp_t, turned)
    assert np.allclose(F.rotate_base_features(f0, 1), f1, atol=1e-5)


def test_render_cost():
    with F.SceneRenderer(_scene(0.4)) as r:
        r.height_maps("box0")
        t0 = time.perf_counter()
        for _ in range(20):
            r.height_maps("box0")
        per_image = (time.perf_counter() - t0) / 40
    assert per_image < 0.010            # aim 2 ms; generous for a loaded CI machine
