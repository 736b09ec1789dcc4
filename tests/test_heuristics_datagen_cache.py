"""datagen's workers generate a family's scenes once per process, not once per labelled scene
(issue 22 item 5: at a few hundred scenes of a standard family the regeneration cost ~50-90 s per
1 s labelling job)."""
from treetamp.heuristics import datagen as D


def test_jobs_of_one_family_generate_its_scenes_once(tmp_path, monkeypatch):
    calls = []
    real = D.scenes_of

    def counting(family, count, seed):
        calls.append((family, count, seed))
        return real(family, count, seed)

    monkeypatch.setattr(D, "scenes_of", counting)
    D._scenes_cached.cache_clear()
    (tmp_path / "shards").mkdir()
    try:
        names = [D._job(("stacking", 7, i, 3, 0, str(tmp_path), 8, 1))[0] for i in (0, 2)]
    finally:
        D._scenes_cached.cache_clear()
    assert calls == [("stacking", 3, 7)]
    assert names == [s.name for s in real("stacking", 3, 7)[0:3:2]]
    assert sorted(p.name for p in (tmp_path / "shards").iterdir()) == sorted(f"{n}.npz" for n in names)
