"""The one adapter to the external top-k planner (K*, from the `kstar-planner` wheel).

A call is Fast Downward's translator (PDDL -> output.sas) then the `downward` search binary
(output.sas -> plans.json). `top_k` runs the translator inside this process and reuses exact
answers (plancache); `top_k_subprocess` runs both as processes, as the planner's own driver
does, and is the reference the fast path is tested against. The search binary is always a
process: it reads one task and exits, and it is the part that honours the timeout.
"""
from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from treetamp.skeleton import plancache

DEFAULT_HEURISTIC = "lmcut(transform=undo_to_origin())"


@dataclass(frozen=True)
class PlannerPlan:
    cost: float
    actions: tuple[tuple[str, ...], ...]        # ("name", "arg1", ...) in the planner's names


@dataclass(frozen=True)
class PlannerResult:
    plans: tuple[PlannerPlan, ...]
    exhausted: bool          # the planner found fewer than asked for: no more plans exist
    output: str
    cached: bool = False     # served by plancache (output is then the log of the first run)


class PlannerError(RuntimeError):
    pass


def _build_dir() -> Path:
    import kstar_planner  # the wheel carries the Fast Downward build K* runs on

    return Path(kstar_planner.__file__).parent / "builds" / "release" / "bin"


@lru_cache(maxsize=1)
def planner_id() -> str:
    """What identifies the planner for the cache: wheel version and the files that run."""
    try:
        # The wheel's own version module: importlib.metadata costs ~20 ms of a cold solve.
        from kstar_planner.__version__ import __commit_id__, __version__
        ident = f"kstar-planner {__version__} {__commit_id__}"
    except ImportError:
        from importlib.metadata import version
        ident = f"kstar-planner {version('kstar-planner')}"
    build = _build_dir()
    for f in (build / "downward", build / "translate" / "translate.py"):
        st = f.stat()
        ident += f";{f.name}:{st.st_size}:{st.st_mtime_ns}"
    return ident


def top_k(domain_pddl: str, problem_pddl: str, k: int, timeout_s: float = 60.0,
          heuristic: str = DEFAULT_HEURISTIC) -> PlannerResult:
    """Ask K* for the k cheapest plans: the answer `top_k_subprocess` gives, faster.

    The translator runs in this process, and answers are reused from plancache when the exact
    same question was asked before (TREETAMP_NO_CACHE=1 turns that off). The in-process
    translation is not interrupted by `timeout_s` (it takes milliseconds on pick problems);
    what is left of it bounds the search, as before.

    LM-cut supports neither axioms nor conditional effects; callers pass `blind()` then."""
    key = plancache.make_key(planner_id(), heuristic, k, domain_pddl, problem_pddl)
    hit = plancache.get(key)
    if hit is not None:
        plans = tuple(PlannerPlan(float(c), tuple(tuple(a) for a in acts))
                      for c, acts in hit["plans"])
        return PlannerResult(plans, bool(hit["exhausted"]), hit["output"], cached=True)
    result = _run(domain_pddl, problem_pddl, k, timeout_s, heuristic, in_process=True)
    plancache.put(key, {"plans": [[p.cost, [list(a) for a in p.actions]] for p in result.plans],
                        "exhausted": result.exhausted, "output": result.output})
    return result


def top_k_subprocess(domain_pddl: str, problem_pddl: str, k: int, timeout_s: float = 60.0,
                     heuristic: str = DEFAULT_HEURISTIC) -> PlannerResult:
    """K* with the translator and the search binary each in a process, never cached."""
    return _run(domain_pddl, problem_pddl, k, timeout_s, heuristic, in_process=False)


def _run(domain_pddl: str, problem_pddl: str, k: int, timeout_s: float, heuristic: str,
         in_process: bool) -> PlannerResult:
    """One K* call in its own temporary directory: the planner writes `output.sas` and
    `plans.json` where it runs."""
    import tempfile       # here, not at the top: a cache hit in a fresh process needs neither

    with tempfile.TemporaryDirectory(prefix="treetamp-kstar-") as tmp:
        work = Path(tmp)
        (work / "domain.pddl").write_text(domain_pddl)
        (work / "problem.pddl").write_text(problem_pddl)
        search = (f"kstar({heuristic}, k={k}, find_unordered_plans=false, "
                  f"dump_plan_files=false, json_file_to_dump=plans.json)")
        build = _build_dir()
        deadline = time.monotonic() + timeout_s
        # The doubling loop asks the same question with a larger k: translate it once.
        sas_key = plancache.make_key(planner_id() + ";output.sas", "", 0, domain_pddl,
                                     problem_pddl)
        sas = plancache.get_translation(sas_key) if in_process else None
        translated = None
        if sas is not None:
            (work / "output.sas").write_text(sas)
            translated = 0, "translator: output.sas of the same text, reused\n"
        elif in_process:
            translated = _translate_in_process(build, work)
            if translated is not None and translated[0] == 0:
                plancache.put_translation(sas_key, (work / "output.sas").read_text())
        if translated is not None:
            code, out = translated
        else:
            # The script and the search binary directly: the package's Python driver around
            # them costs another interpreter start.
            code, out = _process([sys.executable, "-B", str(build / "translate" / "translate.py"),
                                  "domain.pddl", "problem.pddl", "--sas-file", "output.sas"],
                                 work, None, deadline, timeout_s)
        if code == 0:
            code, log = _process([str(build / "downward"), "--search", search], work,
                                 "output.sas", deadline, timeout_s)
            out += log
        plans_file = work / "plans.json"
        plans: list[PlannerPlan] = []
        if plans_file.is_file() and plans_file.stat().st_size:
            for p in json.loads(plans_file.read_text())["plans"]:
                acts = tuple(tuple(a.strip("()").split()) for a in p["actions"])
                plans.append(PlannerPlan(float(p["cost"]), acts))
        elif code not in (0, 11, 12):
            # 11/12: the task is unsolvable or the search space was exhausted.
            raise PlannerError(f"top-k planner failed (exit {code}):\n{out[-2000:]}")
    return PlannerResult(tuple(plans), len(plans) < k, out)


def _translate_in_process(build: Path, work: Path) -> tuple[int, str] | None:
    """(exit code, log) of the translator run here; None when it cannot be imported here,
    and the caller runs its script instead."""
    from treetamp.skeleton.fdtranslate import (TranslateFailed, TranslatorUnavailable,
                                               translate_files)

    try:
        return 0, translate_files(build / "translate", work / "domain.pddl",
                                  work / "problem.pddl", work / "output.sas")
    except TranslateFailed as e:
        return e.code, e.log
    except TranslatorUnavailable:
        return None


def _process(cmd: list[str], cwd: Path, stdin: str | None, deadline: float, timeout_s: float
             ) -> tuple[int, str]:
    import subprocess

    try:
        with open(cwd / stdin) if stdin else open(os.devnull) as fin:
            proc = subprocess.run(cmd, cwd=cwd, stdin=fin, capture_output=True, text=True,
                                  timeout=max(0.1, deadline - time.monotonic()))
    except subprocess.TimeoutExpired as e:
        raise PlannerError(f"top-k planner ran past {timeout_s:.0f} s") from e
    return proc.returncode, proc.stdout + proc.stderr
