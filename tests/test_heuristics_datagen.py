"""The dataset folder: labelling writes complete shards, resumes, upgrades old shards, rechecks zeros."""
import json

import numpy as np
import pytest

from treetamp.errors import InputError
from treetamp.heuristics import datagen as D
from treetamp.heuristics import reach as RC
from treetamp.heuristics.recheck import guide_zeros, recheck_zeros, search_zeros


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    m = D.datagen(["open"], 1, 5, out, workers=1, quiet=True, dense_bases=8, dense_ik_tries=1)
    assert m["scenes_labelled_this_run"] == 1 and m["shards"] == 1
    return out


def test_shards_and_resume(dataset):
    shard = dataset / "shards" / "open-5-000.npz"
    with np.load(shard) as z:
        assert z["reach"].shape == (len(z["targets"]), 5, RC.N_REACH)
        assert z["base_candidate"].shape == (len(z["base_label"]), RC.N_CANDIDATE)
        assert 0 < float(z["label_s"]) < 600        # the scene's labelling time, for the model card
    again = D.datagen(["open"], 1, 5, dataset, workers=1, quiet=True, dense_bases=8, dense_ik_tries=1)
    assert again["scenes_labelled_this_run"] == 0
    runs = json.loads((dataset / "manifest.json").read_text())["runs"]
    assert [r["labelled"] for r in runs] == [1, 0]
    data = D.load_dataset(dataset, grids=True)
    assert data["images"].shape[1:] == (2, 48, 48) and len(data["direction"]) == len(data["reach"])
    assert data["grid"].shape == (len(data["reach"]), 5, RC.N_GRID, RC.N_CANDIDATE)


def test_two_folders_load_as_one_set(dataset, tmp_path):
    (tmp_path / "shards").mkdir()
    D.datagen(["blocked"], 1, 5, tmp_path, workers=1, quiet=True, dense_bases=8, dense_ik_tries=1)
    a, b = D.load_dataset(dataset), D.load_dataset(tmp_path)
    both = D.load_dataset([dataset, tmp_path])
    # shards in scene-name order whatever their folder: blocked's before open's
    assert list(both["scenes"]) == list(b["scenes"]) + list(a["scenes"])
    assert len(both["direction"]) == len(a["direction"]) + len(b["direction"])
    assert np.array_equal(both["direction"], np.concatenate([b["direction"], a["direction"]]))
    # open's candidates point at its own targets, after blocked's
    assert np.array_equal(both["base_target"][len(b["base_target"]):], a["base_target"] + len(b["direction"]))
    with pytest.raises(InputError, match="more than one"):
        D.load_dataset([dataset, dataset])


def test_old_shards_get_the_geometry_features(dataset, tmp_path):
    src = dataset / "shards" / "open-5-000.npz"
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    (tmp_path / "shards").mkdir()
    old = {k: v for k, v in arrays.items() if k not in ("reach", "base_candidate", "feature_version")}
    np.savez_compressed(tmp_path / "shards" / src.name, **old)
    data = D.load_dataset(tmp_path)
    assert np.allclose(data["reach"], arrays["reach"]) and np.allclose(data["base_candidate"], arrays["base_candidate"])
    # features of an older version (same shapes or not) are recomputed too
    np.savez_compressed(tmp_path / "shards" / src.name, **dict(arrays, feature_version=np.array(2),
                                                                reach=np.zeros_like(arrays["reach"])))
    assert np.allclose(D.load_dataset(tmp_path)["reach"], arrays["reach"])
    # a shard whose scene the generator no longer makes is refused, not silently mislabelled
    old["scene_index"] = np.array(3)
    np.savez_compressed(tmp_path / "shards" / "open-5-003.npz", **old)
    with pytest.raises(InputError, match="no longer"):
        D.load_dataset(tmp_path)


def test_recheck_zeros_runs_once(dataset):
    with np.load(dataset / "shards" / "open-5-000.npz") as z:
        zeros = int(((z["direction"] == 0) & np.isin(z["reason"], [3, 4])).sum())
    r = recheck_zeros(dataset, None, threshold=0.0, workers=1, quiet=True, proposals=3)
    with np.load(dataset / "shards" / "open-5-000.npz") as z:
        assert "rechecked" in z.files and "proposals_checked" in z.files
        still = int(((z["direction"] == 0) & np.isin(z["reason"], [3, 4])).sum())
    assert r["scenes"] == 1 and r["zeros_checked"] >= zeros > 0 and still == zeros - r["flipped_to_1"]
    assert recheck_zeros(dataset, None, workers=1, quiet=True, proposals=3)["scenes"] == 0


def test_a_later_run_keeps_the_record_of_rechecks(dataset):
    recheck_zeros(dataset, None, threshold=0.0, workers=1, quiet=True, proposals=3)
    before = json.loads((dataset / "manifest.json").read_text())["rechecks"]
    D.datagen(["open"], 1, 5, dataset, workers=1, quiet=True, dense_bases=8, dense_ik_tries=1)
    after = json.loads((dataset / "manifest.json").read_text())
    assert after["rechecks"] == before and len(after["runs"]) >= 2


def test_a_later_run_keeps_every_record_of_the_zeros(dataset):
    # Searches and guided passes are history like rechecks: a run adding scenes keeps them.
    D.record(dataset, "searches", {"seeds": 1})
    D.record(dataset, "guided", {"seeds": 2})
    D.datagen(["open"], 1, 5, dataset, workers=1, quiet=True, dense_bases=8, dense_ik_tries=1)
    after = json.loads((dataset / "manifest.json").read_text())
    assert after["searches"][-1] == {"seeds": 1} and after["guided"][-1] == {"seeds": 2}


def _hide_a_positive(dataset, tmp_path):
    """open-5-000 copied to tmp_path with its first positive relabelled 0 (reason IK): a zero
    known to be wrong. -> (the shard's arrays, their labels, t, d, the copy's zeros)."""
    with np.load(dataset / "shards" / "open-5-000.npz") as z:
        arrays = {k: z[k] for k in z.files}
    y = arrays["direction"].copy()
    t, d = (int(v[0]) for v in np.nonzero(y == 1))
    hidden = dict(arrays, direction=y.copy(), reason=arrays["reason"].copy())
    hidden["direction"][t, d], hidden["reason"][t, d] = 0, 4
    (tmp_path / "shards").mkdir()
    np.savez_compressed(tmp_path / "shards" / "open-5-000.npz", **hidden)
    zeros = int(((hidden["direction"] == 0) & np.isin(hidden["reason"], [3, 4])).sum())
    return arrays, y, t, d, zeros


def test_search_zeros_finds_a_hidden_positive_and_runs_once(dataset, tmp_path):
    # A positive relabelled 0 (reason IK) is a zero known to be wrong: the model-free search
    # must find its grasp again, and leave the true positives and the shard's other data alone.
    arrays, y, t, d, zeros = _hide_a_positive(dataset, tmp_path)
    r = search_zeros(tmp_path, seeds=200, ik_tries=1, workers=1, quiet=True)
    with np.load(tmp_path / "shards" / "open-5-000.npz") as z:
        assert z["direction"][t, d] == 1 and np.all(z["direction"][y == 1] == 1)
        assert len(z["searched"]) == zeros == r["zeros_checked"] and r["flipped_to_1"] >= 1
        assert np.array_equal(z["base_label"], arrays["base_label"])
    assert search_zeros(tmp_path, seeds=200, ik_tries=1, workers=1, quiet=True)["zeros_checked"] == 0
    assert len(json.loads((tmp_path / "manifest.json").read_text())["searches"]) == 2


def test_guide_zeros_finds_a_hidden_positive_with_the_base_network(dataset, tmp_path):
    # The same hidden positive: the shipped base network's best few of the ring seeds must give
    # its grasp back; every zero is guided once, and nothing but the labels changes.
    arrays, y, t, d, zeros = _hide_a_positive(dataset, tmp_path)
    r = guide_zeros(tmp_path, None, seeds=500, proposals=3, workers=1, quiet=True)
    with np.load(tmp_path / "shards" / "open-5-000.npz") as z:
        assert z["direction"][t, d] == 1 and np.all(z["direction"][y == 1] == 1)
        assert len(z["guided"]) == zeros == r["zeros_checked"] and r["flipped_to_1"] >= 1
        assert np.array_equal(z["base_label"], arrays["base_label"]) and np.array_equal(z["images"], arrays["images"])
    assert guide_zeros(tmp_path, None, seeds=500, workers=1, quiet=True)["zeros_checked"] == 0
    assert len(json.loads((tmp_path / "manifest.json").read_text())["guided"]) == 2
