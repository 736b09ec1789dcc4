"""The Ray backend on a local Ray instance gives the same rows as the local backend."""
from __future__ import annotations

from pathlib import Path

import pytest

from treetamp.bench import results
from treetamp.bench.runner import BenchConfig, Execution, run_bench
from treetamp.bench.trials import DETERMINISTIC

from .test_bench_runner import ROOT, fake_trial, make_scenes

ray = pytest.importorskip("ray", reason="the Ray backend needs `pip install ray==2.60.0`")


@pytest.fixture(scope="module")
def local_ray():
    # One local instance for the module (start-up costs seconds). Workers must import the
    # fake trial function from tests/, hence PYTHONPATH in their environment.
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(ROOT)}})
    yield ray
    ray.shutdown()


def _table(folder: Path) -> list[tuple]:
    return sorted(tuple(r[c] for c in DETERMINISTIC) for r in results.read_rows(folder / "trials.csv"))


def test_ray_rows_equal_local_rows_for_the_same_seeds(tmp_path, local_ray):
    scenes = make_scenes(tmp_path / "s", ["r1", "r2", "raise-r3"])
    cfg = BenchConfig(scenes=[str(scenes)], policies=["random", "learned"], repeats=2)
    run_bench(tmp_path / "local", cfg, Execution(workers=2, progress=False), trial_fn=fake_trial)
    summary = run_bench(tmp_path / "ray", cfg, Execution(backend="ray", progress=False),
                        trial_fn=fake_trial)
    assert summary.ran == 12 and summary.bench_failures == 4        # raise-r3 x 2 policies x 2
    assert _table(tmp_path / "ray") == _table(tmp_path / "local")
    inv = results.read_run(tmp_path / "ray")["invocations"][-1]
    assert inv["backend"] == "ray" and inv["ray_cluster"]["CPU"] == 2.0
    assert inv["versions"]["ray"]


def test_ray_real_solves_match_local(tmp_path, local_ray):
    cfg = BenchConfig(scenes=["open"], count=2, policies=["random"], repeats=1, time_limit=20)
    run_bench(tmp_path / "local", cfg, Execution(workers=2, progress=False))
    run_bench(tmp_path / "ray", cfg, Execution(backend="ray", progress=False))
    local = _table(tmp_path / "local")
    assert len(local) == 2 and all(r[DETERMINISTIC.index("stop_reason")] != "error" for r in local)
    assert _table(tmp_path / "ray") == local


def _sees_its_file(trial, settings):
    text = Path(trial.path).read_text()
    return {"solved": "name: shipped" in text, "stop_reason": "solved"}


def test_a_worker_without_the_scene_file_gets_its_text(tmp_path):
    from treetamp.bench.ray_backend import _ray_task
    from treetamp.bench.trials import Trial, TrialSettings

    trial = Trial("shipped", "f", str(tmp_path / "elsewhere" / "shipped.yaml"), "random", 0, 1)
    row = _ray_task(_sees_its_file, trial, TrialSettings(), "name: shipped\n")
    assert row["solved"] is True and row["scene_file"] == trial.path
