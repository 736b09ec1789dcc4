"""report.md and the plots: from synthetic rows (exact numbers) and from a small real run."""
from __future__ import annotations

import json
import math

import pytest

from treetamp.bench import results
from treetamp.cli import main
from treetamp.bench.report import build_report
from treetamp.bench.stats import group, paired_success, paired_times

PNG = b"\x89PNG\r\n\x1a\n"


def _row(scene, family, policy, repeat, solved, t, stop=None, error=""):
    return {"scene": scene, "family": family, "policy": policy, "repeat": repeat, "seed": 1,
            "solved": solved, "validated": solved, "time_total_s": t, "time_search_s": t / 2,
            "iterations": 3, "nodes": 9, "skeletons": 1, "ik_calls": 2,
            "failure": "" if solved else "inverse-kinematics:ik-unreachable=2",
            "stop_reason": stop or ("solved" if solved else "exhausted"), "error": error}


def _write(folder, rows):
    with results.TrialsFile(folder / "trials.csv") as w:
        for r in rows:
            w.append(r)


def synthetic_rows():
    rows = []
    for i in range(10):        # open: random 1..10 s, learned a quarter of that
        rows.append(_row(f"o{i}", "open", "random", 0, i != 0, float(i + 1)))
        rows.append(_row(f"o{i}", "open", "learned", 0, True, (i + 1) / 4))
    for i in range(4):         # blocked: learned loses one trial to a crash
        rows.append(_row(f"b{i}", "blocked", "random", 0, i % 2 == 0, 2.0))
        rows.append(_row(f"b{i}", "blocked", "learned", 0, i != 3, 1.0) if i != 3 else
                    _row(f"b{i}", "blocked", "learned", 0, False, 0.0, stop="crash",
                         error="worker process died (exit code -11) during this trial"))
    return rows


def test_statistics_per_family_and_policy():
    rows = synthetic_rows()
    families, policies, g = group(rows)
    assert families == ["open", "blocked"] and policies == ["random", "learned"]
    r = g[("open", "random")]
    assert r.n == 10 and r.solved == 9 and r.time("median") == 5.5 and r.time("mean") == 5.5
    assert math.isclose(r.time("p90"), 9.1)
    assert r.time("median", solved_only=True) == 6.0
    lost = g[("blocked", "learned")]
    assert lost.n == 4 and lost.bench_failures == 1 and len(lost.times) == 3
    assert len(paired_times(rows, "random", "learned")) == 13        # the crash has no pair
    assert len(paired_success(rows, "random", "learned", "open")) == 10


def test_report_from_synthetic_rows(tmp_path):
    _write(tmp_path, synthetic_rows())
    md = build_report(tmp_path).read_text()
    assert "| open | random | 10 | 90 % | 90 % | 5.50 | 5.50 | 9.10 | 6.00 | 0 |" in md
    assert "| blocked | learned | 4 | 75 % |" in md
    assert "| open family: learned vs random (mean, same trials) | -72 % | -75 % (10 pairs) |" in md
    assert "| all families: success, learned − random | +6 % | +15 % (13 pairs) |" in md
    assert "27.7 s" in md and "7.5 s" in md and "different hardware" in md
    assert "worker process died" in md and "No run.json" in md
    for png in ("time_boxplot.png", "success_rate.png"):
        data = (tmp_path / png).read_bytes()
        assert data.startswith(PNG) and len(data) > 5000
        assert f"({png})" in md


def test_standard_types_get_the_published_figures_beside_ours(tmp_path):
    rows = [_row(f"s{i}", "sorting", "learned", 0, i != 0, float(i)) for i in range(4)]
    rows += [_row("k0", "kitchen", "random", 0, False, 90.0)]
    _write(tmp_path, rows)
    md = build_report(tmp_path, plots_too=False).read_text()
    assert "Khodeir et al. 2023" in md and "not re-run" in md
    # solved 3 of 4, their times 1, 2, 3 s: mean 2.00, median 2.00
    assert "| sorting | 66 of 100, 17.0 s | 77 of 100, 21.1 s | – | 3 of 4, 2.00 s (median 2.00 s) |" in md
    assert "| kitchen | 91 of 100, 19.9 s | 94 of 100, 23.9 s | 0 of 1 | – |" in md
    (tmp_path / "picks").mkdir()
    _write(tmp_path / "picks", synthetic_rows())
    assert "published standard-type" not in build_report(tmp_path / "picks", plots_too=False).read_text()


def test_report_of_an_empty_or_missing_folder_is_an_input_error(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "no such bench folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 2
    assert "no trials to report" in capsys.readouterr().err


def test_bench_cli_rejects_bad_options(tmp_path, capsys):
    assert main(["bench", "--address", "1.2.3.4:6379", "--out", str(tmp_path / "o")]) == 2
    assert "--address is for --backend ray" in capsys.readouterr().err
    assert main(["bench", "--policies", "random,greedy", "--scenes", "open-demo",
                 "--out", str(tmp_path / "o")]) == 2
    assert "unknown policy 'greedy'" in capsys.readouterr().err


def test_report_from_a_small_real_run(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["bench", "--scenes", "open", "unreachable", "--count", "1", "--repeats", "2",
            "--policies", "random,learned", "--workers", "2", "--time-limit", "20",
            "--no-progress", "--out", str(out)]
    assert main(argv) == 0
    first = capsys.readouterr()
    assert "8 trial(s) run" in first.out
    rows = results.read_rows(out / "trials.csv")
    assert len(rows) == 8
    assert sorted({p.name for p in (out / "scenes").iterdir()}) == ["open", "unreachable"]
    assert all(r["stop_reason"] in ("solved", "exhausted", "time") for r in rows)
    assert all(float(r["time_total_s"]) > 0 and int(r["skeletons"]) >= 1 for r in rows)
    for policy in ("random", "learned"):     # open is solved, unreachable answered "no plan"
        mine = {r["family"]: r["solved"] for r in rows if r["policy"] == policy}
        assert mine == {"open": "True", "unreachable": "False"}, mine
    # Resuming the finished run with the stored definition does nothing, then reports.
    assert main(["bench", "--resume", "--no-progress", "--report", "--out", str(out)]) == 0
    again = capsys.readouterr()
    assert "0 trial(s) run" in again.out and "(8 already done)" in again.out
    md = (out / "report.md").read_text()
    assert "| open | random | 2 |" in md and "| unreachable | learned | 2 | 0 % |" in md
    assert "8 of 8 planned (finished)" in md and "(2 pairs)" in md
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["count"] == 1 and run["invocations"][0]["command"][:2] == ["treetamp", "bench"]
    # the machine's speed, by a fixed job, beside the run's times
    ref = run["invocations"][-1]["machine"]["reference_s"]
    assert 0 < ref < 60 and f"machine reference job: {ref:.3f} s" in md
    assert (out / "time_boxplot.png").read_bytes().startswith(PNG)
