"""`treetamp report DIR`: report.md with tables, the paper's figures beside ours, and plots."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from treetamp.bench import plots, results
from treetamp.bench.published import published_table
from treetamp.bench.stats import GroupStats, group, paired_success, paired_times
from treetamp.errors import InputError

REPORT = "report.md"

# The paper's headline figures (DESIGN §10), measured on the authors' hardware and
# implementation: a frame of reference, not a target this machine can be held to.
PAPER = {
    "open_random_s": 27.7,
    "open_learned_s": 7.5,
    "open_change": -0.72,
    "overall_ratio": 0.5,
    "success_gain": 0.06,
}


def _s(x: float, nd: int = 2) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def _pct(x: float, signed: bool = False) -> str:
    if x is None or math.isnan(x):
        return "–"
    return f"{100 * x:+.0f} %" if signed else f"{100 * x:.0f} %"


def _removable(rows) -> dict[tuple[str, str], int]:
    """Plans' removable actions (skeleton/removable.py) per (family, policy); rows written
    before the column existed count 0."""
    out: dict[tuple[str, str], int] = {}
    for r in rows:
        try:
            n = int(float(r.get("removable") or 0))
        except ValueError:
            n = 0
        key = (r.get("family") or "unknown", r["policy"])
        out[key] = out.get(key, 0) + n
    return out


def _results_table(families: list[str], policies: list[str],
                   groups: dict[tuple[str, str], GroupStats],
                   removable: Mapping[tuple[str, str], int] | None = None) -> list[str]:
    out = ["| family | policy | trials | success | validated | mean [s] | median [s] | p90 [s] "
           "| median solved [s] | lost | removable |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for fam in families:
        for pol in policies:
            g = groups.get((fam, pol))
            if g is None:
                continue
            out.append(f"| {fam} | {pol} | {g.n} | {_pct(g.success)} | "
                       f"{_pct(g.validated / g.n if g.n else math.nan)} | {_s(g.time('mean'))} | "
                       f"{_s(g.time('median'))} | {_s(g.time('p90'))} | "
                       f"{_s(g.time('median', solved_only=True))} | {g.bench_failures} | "
                       f"{(removable or {}).get((fam, pol), 0)} |")
    return out


def _ratio(pairs: list[tuple[float, float]]) -> float:
    """Mean time of the second policy over the first's, on the same trials."""
    if not pairs:
        return math.nan
    a = float(np.mean([p[0] for p in pairs]))
    return float(np.mean([p[1] for p in pairs])) / a if a > 0 else math.nan


def _med_mean(med: float, mean: float) -> str:
    return "–" if math.isnan(med) else f"median {med:.2f} s, mean {mean:.2f} s"


def _paper_table(rows, families, policies, groups) -> list[str]:
    rnd, lrn = groups.get(("open", "random")), groups.get(("open", "learned"))
    both = "random" in policies and "learned" in policies
    open_pairs = paired_times(rows, "random", "learned", "open") if both else []
    all_pairs = paired_times(rows, "random", "learned") if both else []

    succ = paired_success(rows, "random", "learned") if both else []
    gain = (sum(b for _, b in succ) - sum(a for a, _ in succ)) / len(succ) if succ else math.nan
    open_change = _ratio(open_pairs) - 1 if open_pairs else math.nan
    r_med = rnd.time("median") if rnd else math.nan
    r_mean = rnd.time("mean") if rnd else math.nan
    l_med = lrn.time("median") if lrn else math.nan
    l_mean = lrn.time("mean") if lrn else math.nan
    return [
        "| figure | paper | ours |",
        "|---|---:|---:|",
        f"| open family, random decisions: time | {PAPER['open_random_s']} s | "
        f"{_med_mean(r_med, r_mean)} |",
        f"| open family, learned heuristic: time | {PAPER['open_learned_s']} s | "
        f"{_med_mean(l_med, l_mean)} |",
        f"| open family: learned vs random (mean, same trials) | {_pct(PAPER['open_change'], True)} "
        f"| {_pct(open_change, True)} ({len(open_pairs)} pairs) |",
        f"| all families: learned time / random time (mean, same trials) | "
        f"≈ {PAPER['overall_ratio']} | {_s(_ratio(all_pairs))} ({len(all_pairs)} pairs) |",
        f"| all families: success, learned − random | {_pct(PAPER['success_gain'], True)} "
        f"| {_pct(gain, True)} ({len(succ)} pairs) |",
    ]


def _failures(families, policies, groups) -> list[str]:
    out: list[str] = []
    for fam in families:
        for pol in policies:
            g = groups.get((fam, pol))
            if g is None or not (g.reasons or g.errors):
                continue
            top = ", ".join(f"{s}: {r} ×{n}" for (s, r), n in g.reasons.most_common(4))
            out.append(f"- **{fam} / {pol}**: {top or 'no planner failures'}")
            for msg, n in g.errors.most_common(3):
                out.append(f"  - lost ×{n}: `{msg[:240]}`")
    return out


def _generated(cfg: Mapping[str, Any]) -> str:
    """The generation settings, when some scene was a family name (files and folders are
    read as they are: --count and --scene-seed did not apply)."""
    if all(Path(str(s)).exists() or str(s).endswith((".yaml", ".yml")) for s in cfg.get("scenes", [])):
        return ""
    return f" (count {cfg.get('count')}, scene seed {cfg.get('scene_seed')})"


def _run_lines(run: Mapping[str, Any] | None, n_rows: int) -> list[str]:
    if not run:
        return [f"No run.json: {n_rows} trial rows read.", ""]
    cfg, invs = run.get("config", {}), run.get("invocations", [])
    first, last = (invs[0] if invs else {}), (invs[-1] if invs else {})
    m, v = last.get("machine", {}), last.get("versions", {})
    planned = run.get("trials_planned", n_rows)
    lines = [
        f"- trials: {n_rows} of {planned} planned ({run.get('status', '?')}); "
        f"{len(invs)} invocation(s)",
        f"- scenes: {' '.join(map(str, cfg.get('scenes', [])))}{_generated(cfg)}; "
        f"policies {', '.join(cfg.get('policies', []))}; "
        f"{cfg.get('repeats')} repeats; time limit {cfg.get('time_limit')} s; k {cfg.get('k')}",
        f"- command: `{' '.join(map(str, first.get('command', [])))}`",
        f"- machine: {m.get('cpu')} ({m.get('cpus_usable')} usable CPUs, {m.get('memory_gib')} GiB), "
        f"{m.get('platform')}; backend {last.get('backend')}, {last.get('workers')} workers",
        f"- machine reference job: {_s(m.get('reference_s'), 3)} s (a fixed Python and NumPy job, "
        "bench/results.reference_s, timed as the run started: compare it before comparing two runs' times)",
        "- versions: " + ", ".join(f"{k} {val}" for k, val in v.items() if val is not None),
        "",
    ]
    if n_rows < planned:
        lines[-1:] = [f"**Incomplete**: {planned - n_rows} trials missing; finish with "
                      "`treetamp bench --resume --out DIR`.", ""]
    return lines


def build_report(out_dir: str | Path, plots_too: bool = True) -> Path:
    out = Path(out_dir)
    rows = results.current_rows(results.read_rows(out / results.TRIALS))
    if not rows:
        raise InputError("no trials to report (expected a bench folder with trials.csv)", str(out))
    run = results.read_run(out)
    families, policies, groups = group(rows)
    lines = [f"# Bench report: {out.name}", ""]
    lines += _run_lines(run, len({(r['scene'], r['policy'], r['repeat']) for r in rows}))
    lines += ["## Results per family and policy", "",
              "Time: from loading the scene to the plan (skeletons included), for trials where "
              "the planner answered (a plan or \"no plan\"). *Lost*: trials the bench recorded as "
              "an error, a crash or a timeout; they count as failures and have no time. "
              "*Removable*: actions of the returned plans that the goal does not need "
              "(skeleton/removable.py), all trials together; 0 is the aim.", ""]
    lines += _results_table(families, policies, groups, _removable(rows))
    if "unreachable" in families:
        lines += ["", "In `unreachable` the right answer is \"no plan\" (pick-only domain): its "
                      "success rate is expected near 0 and its time is how fast the planner gives up."]
    lines += ["", "## Beside the paper", "",
              "The paper's figures come from its own implementation on different hardware; "
              "they frame our numbers, they are not a like-for-like comparison. \"Same trials\": "
              "the policies' times are compared on the (scene, seed) pairs both answered.", ""]
    lines += _paper_table(rows, families, policies, groups)
    published = published_table(families, policies, groups)
    if published:
        lines += ["", "## Beside the published standard-type figures", ""] + published
    if plots_too:
        plots.time_boxplot(families, policies, groups, out / plots.TIME_PNG)
        plots.success_bars(families, policies, groups, out / plots.SUCCESS_PNG)
        lines += ["", "## Plots", "", f"![planning time]({plots.TIME_PNG})", "",
                  f"![success rate]({plots.SUCCESS_PNG})"]
    fails = _failures(families, policies, groups)
    if fails:
        lines += ["", "## Why trials failed (most frequent, by stream)", ""] + fails
    path = out / REPORT
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
