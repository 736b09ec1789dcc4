"""The standard TAMP problem types' published figures, beside ours in a bench report.

Khodeir, Agro and Shkurti (RA-L 2023, "Learning to Search in Task and Motion Planning with
Streams"): 100 instances per type at its largest size, 90 s each, a fixed 7-DoF arm, 2 CPU
cores. Printed as published, never re-run here: their robot, scenes and machine are not ours.
"""
from __future__ import annotations

from typing import Mapping

from treetamp.bench.stats import GroupStats

SOURCE = "Khodeir et al. 2023"
# type -> ((PDDLStream adaptive: solved of 100, mean on solved [s]), (their learned planner: ...))
PUBLISHED: dict[str, tuple[tuple[int, float], tuple[int, float]]] = {
    "clutter": ((54, 31.0), (54, 12.2)),
    "nonmonotonic": ((27, 31.5), (58, 33.9)),
    "sorting": ((66, 17.0), (77, 21.1)),
    "stacking": ((47, 17.0), (54, 7.9)),
    "distractors": ((77, 47.8), (100, 9.7)),
    "kitchen": ((91, 19.9), (94, 23.9)),
}


def _ours(g: GroupStats | None) -> str:
    if g is None or not g.n:
        return "–"
    mean = g.time("mean", solved_only=True)
    med = g.time("median", solved_only=True)
    if not g.solved_times:
        return f"{g.solved} of {g.n}"
    return f"{g.solved} of {g.n}, {mean:.2f} s (median {med:.2f} s)"


def published_table(families: list[str], policies: list[str],
                    groups: Mapping[tuple[str, str], GroupStats]) -> list[str]:
    """Markdown lines for the standard types among `families`; [] when there are none."""
    types = [f for f in families if f in PUBLISHED]
    if not types:
        return []
    head = ("| type | PDDLStream adaptive, published | their learned, published | "
            + " | ".join(f"ours, {p}" for p in policies) + " |")
    out = [f"Solved, and the mean time on solved trials. Published: {SOURCE}, solved of 100 "
           "(as printed, not re-run here); ours: solved of the trials run (validated: the table above).", "",
           head, "|---|---|---|" + "---|" * len(policies)]
    for t in types:
        (ps, pt), (ls, lt) = PUBLISHED[t]
        ours = " | ".join(_ours(groups.get((t, p))) for p in policies)
        out.append(f"| {t} | {ps} of 100, {pt} s | {ls} of 100, {lt} s | {ours} |")
    return out
