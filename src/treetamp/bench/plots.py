"""PNG figures for the report: time box plots (the paper's figure 5) and success bars.

Figure 5 of the paper shows, per scenario family, a box of planning times for random
decisions beside one for the learned heuristic. Here: families along x, one box per policy
side by side, one colour per policy, whiskers at 1.5 IQR, outliers as dots. matplotlib is
imported only here, with the Agg backend (no display on a bench machine).
"""
from __future__ import annotations

from pathlib import Path

from treetamp.bench.stats import GroupStats

# The paper's two colours, roughly: random decisions in grey-blue, the heuristic in orange.
COLORS = {"random": "#4c72b0", "learned": "#dd8452"}
FALLBACK = ["#55a868", "#c44e52", "#8172b3", "#937860"]
TIME_PNG = "time_boxplot.png"
SUCCESS_PNG = "success_rate.png"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _color(policy: str, policies: list[str]) -> str:
    if policy in COLORS:
        return COLORS[policy]
    return FALLBACK[policies.index(policy) % len(FALLBACK)]


def _label(policy: str) -> str:
    return {"random": "random decisions", "learned": "learned heuristic"}.get(policy, policy)


def _offsets(n: int, width: float) -> list[float]:
    return [(i - (n - 1) / 2) * width for i in range(n)]


def time_boxplot(families: list[str], policies: list[str],
                 groups: dict[tuple[str, str], GroupStats], path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(1.9 * len(families) + 2.5, 4.2), dpi=120)
    width = 0.8 / max(1, len(policies))
    all_times: list[float] = []
    for j, pol in enumerate(policies):
        data, pos = [], []
        for i, fam in enumerate(families):
            g = groups.get((fam, pol))
            if g and g.times:
                data.append(g.times)
                pos.append(i + _offsets(len(policies), width)[j])
                all_times += g.times
        if not data:                      # e.g. a policy whose every trial errored
            ax.plot([], [], "s", color=_color(pol, policies), alpha=0.3,
                    label=f"{_label(pol)} (no answered trials)")
            continue
        c = _color(pol, policies)
        ax.boxplot(data, positions=pos, widths=width * 0.85, patch_artist=True,
                   boxprops=dict(facecolor=c, alpha=0.75, edgecolor="black"),
                   medianprops=dict(color="black", linewidth=1.5),
                   flierprops=dict(marker="o", markersize=3, markerfacecolor=c, alpha=0.6,
                                   markeredgecolor="none"),
                   whiskerprops=dict(color="black"), capprops=dict(color="black"))
        ax.plot([], [], "s", color=c, label=_label(pol))        # legend entry
    ax.set_xticks(range(len(families)))
    ax.set_xticklabels(families)
    ax.set_xlim(-0.6, len(families) - 0.4)
    ax.set_xlabel("scenario family")
    ax.set_ylabel("planning time [s] (scene load to plan)")
    # Times span 0.1 s to the budget: a log axis keeps the easy families readable.
    if all_times and min(all_times) > 0 and max(all_times) / min(all_times) > 50:
        ax.set_yscale("log")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left", frameon=False, fontsize=8)
    ax.set_title("Planning time per family and policy")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def success_bars(families: list[str], policies: list[str],
                 groups: dict[tuple[str, str], GroupStats], path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(1.9 * len(families) + 2.5, 3.8), dpi=120)
    width = 0.8 / max(1, len(policies))
    for j, pol in enumerate(policies):
        xs, ys = [], []
        for i, fam in enumerate(families):
            g = groups.get((fam, pol))
            if g and g.n:
                xs.append(i + _offsets(len(policies), width)[j])
                ys.append(100 * g.success)
        bars = ax.bar(xs, ys, width * 0.9, color=_color(pol, policies), label=_label(pol),
                      edgecolor="black", linewidth=0.6)
        for b, y in zip(bars, ys):
            ax.annotate(f"{y:.0f}", (b.get_x() + b.get_width() / 2, y), ha="center",
                        va="bottom", fontsize=8, xytext=(0, 2), textcoords="offset points")
    ax.set_xticks(range(len(families)))
    ax.set_xticklabels(families)
    ax.set_ylim(0, 122)
    ax.set_ylabel("success rate [%]")
    ax.set_xlabel("scenario family")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper center", ncol=max(1, len(policies)), frameon=False, fontsize=8)
    ax.set_title("Success rate per family and policy")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
