"""The one adapter to the external top-k planner (K*, from the `kstar-planner` wheel)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class PlannerPlan:
    cost: float
    actions: tuple[tuple[str, ...], ...]        # ("name", "arg1", ...) in the planner's names


@dataclass(frozen=True)
class PlannerResult:
    plans: tuple[PlannerPlan, ...]
    exhausted: bool          # the planner found fewer than asked for: no more plans exist
    output: str


class PlannerError(RuntimeError):
    pass


def _build_dir() -> Path:
    import kstar_planner  # the wheel carries the Fast Downward build K* runs on

    return Path(kstar_planner.__file__).parent / "builds" / "release" / "bin"


def top_k(domain_pddl: str, problem_pddl: str, k: int, timeout_s: float = 60.0,
          heuristic: str = "lmcut(transform=undo_to_origin())") -> PlannerResult:
    """Ask K* for the k cheapest plans. Each call runs in its own temporary directory,
    because the planner writes `output.sas` and `found_plans/` where it runs.

    LM-cut supports neither axioms nor conditional effects; callers pass `blind()` then."""
    with tempfile.TemporaryDirectory(prefix="treetamp-kstar-") as tmp:
        work = Path(tmp)
        (work / "domain.pddl").write_text(domain_pddl)
        (work / "problem.pddl").write_text(problem_pddl)
        search = (f"kstar({heuristic}, k={k}, find_unordered_plans=false, "
                  f"dump_plan_files=false, json_file_to_dump=plans.json)")
        # The translator and the search binary directly: the package's Python driver around
        # them costs another interpreter start (~80 ms of a ~180 ms call).
        build = _build_dir()
        steps = [([sys.executable, "-B", str(build / "translate" / "translate.py"), "domain.pddl",
                   "problem.pddl", "--sas-file", "output.sas"], None),
                 ([str(build / "downward"), "--search", search], "output.sas")]
        out = ""
        deadline = time.monotonic() + timeout_s
        for cmd, stdin in steps:
            try:
                with open(work / stdin) if stdin else open(os.devnull) as fin:
                    proc = subprocess.run(cmd, cwd=work, stdin=fin, capture_output=True, text=True,
                                          timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired as e:
                raise PlannerError(f"top-k planner ran past {timeout_s:.0f} s") from e
            out += proc.stdout + proc.stderr
            if proc.returncode != 0:
                break
        plans_file = work / "plans.json"
        plans: list[PlannerPlan] = []
        if plans_file.is_file() and plans_file.stat().st_size:
            for p in json.loads(plans_file.read_text())["plans"]:
                acts = tuple(tuple(a.strip("()").split()) for a in p["actions"])
                plans.append(PlannerPlan(float(p["cost"]), acts))
        elif proc.returncode not in (0, 11, 12):
            # 11/12: the task is unsolvable or the search space was exhausted.
            raise PlannerError(f"top-k planner failed (exit {proc.returncode}):\n{out[-2000:]}")
    return PlannerResult(tuple(plans), len(plans) < k, out)
