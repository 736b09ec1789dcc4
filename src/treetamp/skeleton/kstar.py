"""The one adapter to the external top-k planner (K*, from the `kstar-planner` wheel).

A call is Fast Downward's translator (PDDL -> output.sas) then the `downward` search binary
(output.sas -> plans.json). `top_k` runs the translator inside this process and reuses exact
answers (plancache); `top_k_subprocess` runs both as processes, as the planner's own driver
does, and is the reference the fast path is tested against. The search binary is always a
process: it reads one task and exits, and the process boundary enforces its timeout; the
in-process translation is interrupted at the same deadline (`_until`). Running out of time
raises PlannerTimeout; each call's folder is named after its pid, so the folders of killed
processes can be told from live ones and removed (`_prune_stale_dirs`).
"""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from functools import lru_cache
from itertools import chain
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


class PlannerTimeout(PlannerError):
    """K* ran out of the time it was given: "no more skeletons for now", not a fault.
    Callers with a budget (engine.skeletons) catch it and let the budget end the solve."""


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
    same question was asked before (TREETAMP_NO_CACHE=1 turns that off). `timeout_s` bounds
    the whole call: the in-process translation is interrupted at it in the main thread (in
    another thread it runs to its end: milliseconds on pick problems, seconds on a large
    set-aside tier), and what is left of it bounds the search binary.

    LM-cut supports neither axioms nor conditional effects; callers pass `blind()` then.
    A cached answer is served whatever `timeout_s`; without one, `timeout_s <= 0` raises
    PlannerTimeout at once (no time is left to plan in)."""
    key = plancache.make_key(planner_id(), heuristic, k, domain_pddl, problem_pddl)
    hit = plancache.get(key, parse=lambda e: _parse_entry(e, k))
    if hit is not None:
        return hit
    if not timeout_s > 0:            # NaN included
        raise PlannerTimeout("top-k planner had no time left")
    return _keep(key, _run(domain_pddl, problem_pddl, k, timeout_s, heuristic, in_process=True))


def _keep(key: str, result: PlannerResult) -> PlannerResult:
    """`result` into plancache under `key` (as `_parse_entry` reads it back); returned."""
    plancache.put(key, {"plans": [[p.cost, [list(a) for a in p.actions]] for p in result.plans],
                        "exhausted": result.exhausted, "output": result.output},
                  value=PlannerResult(result.plans, result.exhausted, result.output, cached=True))
    return result


# One good plan, fast: weighted A* (w = 2) on FF with its preferred operators, lazily. Where
# a question is a conjunction of independent parts (clutter of 18: six targets, each behind
# its own boxes), A* with LM-cut (h = 36, cost 48) closes every interleaving of the parts
# before it reaches the cost of any plan (f = 42 after 64 s); this answers in 0.1 s.
SATISFICING = "lazy_wastar([ff()], w=2, preferred=[ff()])"


def one_plan(domain_pddl: str, problem_pddl: str, timeout_s: float = 60.0,
             search: str = SATISFICING) -> PlannerResult:
    """One plan, not the cheapest for sure, from the same Fast Downward build (cached as
    top_k's answers are). `exhausted`: no plan at all, the search space run out (a plan
    found says nothing of the others)."""
    key = plancache.make_key(planner_id(), "one-plan:" + search, 1, domain_pddl, problem_pddl)
    hit = plancache.get(key, parse=lambda e: _parse_entry(e, 1))
    if hit is not None:
        return hit
    if not timeout_s > 0:
        raise PlannerTimeout("planner had no time left")
    return _keep(key, _run(domain_pddl, problem_pddl, 1, timeout_s, "", in_process=True, search=search))


def _parse_entry(entry: dict, k: int) -> PlannerResult | None:
    """A cached answer as a PlannerResult, if it has exactly the shape `top_k` stores: at most
    k plans of a finite, non-negative cost and non-empty actions of non-empty names, and
    `exhausted` as `_run` computes it. None otherwise (the checksum already caught changed
    bytes; this catches an entry some other code wrote under the same format)."""
    plans = entry["plans"]
    if (len(entry) != 3 or type(plans) is not list or len(plans) > k
            or entry["exhausted"] is not (len(plans) < k)
            or type(entry["output"]) is not str):
        return None
    out, names = [], set()
    for cost, acts in plans:              # a plan of another length raises: a miss
        if (type(cost) not in (int, float) or not 0 <= cost < math.inf or type(acts) is not list
                or (acts and set(map(type, acts)) != {list})):
            return None
        actions = tuple(map(tuple, acts))
        if not all(actions):
            return None
        names.update(chain.from_iterable(actions))      # a list among them raises: a miss
        out.append(PlannerPlan(float(cost), actions))
    if names and (set(map(type, names)) != {str} or "" in names):
        return None
    return PlannerResult(tuple(out), entry["exhausted"], entry["output"], cached=True)


def top_k_subprocess(domain_pddl: str, problem_pddl: str, k: int, timeout_s: float = 60.0,
                     heuristic: str = DEFAULT_HEURISTIC) -> PlannerResult:
    """K* with the translator and the search binary each in a process, never cached."""
    return _run(domain_pddl, problem_pddl, k, timeout_s, heuristic, in_process=False)


def _run(domain_pddl: str, problem_pddl: str, k: int, timeout_s: float, heuristic: str,
         in_process: bool, search: str | None = None) -> PlannerResult:
    """One K* call in its own temporary directory: the planner writes `output.sas` and
    `plans.json` where it runs. With `search` (a Fast Downward search of one plan instead
    of K*), the plan is read from found_plans/sas_plan."""
    import tempfile       # here, not at the top: a cache hit in a fresh process needs neither

    _prune_stale_dirs(Path(tempfile.gettempdir()))
    with tempfile.TemporaryDirectory(prefix=f"{DIR_PREFIX}{os.getpid()}-") as tmp:
        work = Path(tmp)
        (work / "domain.pddl").write_text(domain_pddl)
        (work / "problem.pddl").write_text(problem_pddl)
        one = search is not None
        if one:
            (work / "found_plans").mkdir()
        else:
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
            translated = _translate_in_process(build, work, deadline, timeout_s)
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
        if one:
            found = work / "found_plans" / "sas_plan"
            if found.is_file():
                plans.append(_sas_plan(found.read_text()))
            elif code not in (0, 11, 12):
                raise PlannerError(f"planner failed (exit {code}):\n{out[-2000:]}")
            # No plan and a search that ended (11, 12: lazy weighted A* with duplicate
            # detection is complete): the task has none. A timeout raised above instead.
            return PlannerResult(tuple(plans), not plans, out)
        if plans_file.is_file() and plans_file.stat().st_size:
            for p in json.loads(plans_file.read_text())["plans"]:
                acts = tuple(tuple(a.strip("()").split()) for a in p["actions"])
                plans.append(PlannerPlan(float(p["cost"]), acts))
        elif code not in (0, 11, 12):
            # 11/12: the task is unsolvable or the search space was exhausted.
            raise PlannerError(f"top-k planner failed (exit {code}):\n{out[-2000:]}")
    return PlannerResult(tuple(plans), len(plans) < k, out)


def _sas_plan(text: str) -> PlannerPlan:
    """Fast Downward's plan file: one `(name arg ...)` a line, then `; cost = C ...`. The
    goal operator its translator adds for a complex goal is not an action."""
    acts, cost = [], None
    for line in text.splitlines():
        line = line.strip()
        if line.startswith("("):
            act = tuple(line.strip("()").split())
            if act and not act[0].startswith("__"):
                acts.append(act)
        elif line.startswith("; cost ="):
            cost = float(line.split("=")[1].split()[0])
    return PlannerPlan(float(len(acts)) if cost is None else cost, tuple(acts))


DIR_PREFIX = "treetamp-kstar-"        # + the owner's pid + "-" + tempfile's suffix
STALE_AFTER_S = 600.0                 # a folder whose owner cannot be told is stale past this
SWEEP_EVERY_S = 60.0                  # a process looks for stale folders at most this often
_swept_at = -math.inf


def _prune_stale_dirs(tmp: Path) -> None:
    """Remove the K* folders a killed process left behind (a SIGKILL skips TemporaryDirectory's
    cleanup): those whose owner pid is dead, and those without a pid older than STALE_AFTER_S.
    A live owner's folder is never touched, however old: its call may still be running."""
    global _swept_at
    now = time.monotonic()
    if now - _swept_at < SWEEP_EVERY_S:
        return
    _swept_at = now
    import shutil

    try:
        entries = [e for e in os.scandir(tmp) if e.name.startswith(DIR_PREFIX)]
    except OSError:
        return
    wall = time.time()
    for e in entries:
        try:
            if not e.is_dir(follow_symlinks=False) or e.stat().st_uid != os.getuid():
                continue
            pid = _owner_pid(e.name)
            stale = (not _alive(pid)) if pid is not None else wall - e.stat().st_mtime > STALE_AFTER_S
        except OSError:
            continue
        if stale:
            shutil.rmtree(e.path, ignore_errors=True)


def _owner_pid(name: str) -> int | None:
    head = name[len(DIR_PREFIX):].split("-", 1)
    return int(head[0]) if len(head) == 2 and head[0].isdigit() else None


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True           # someone else's process, or not ours to judge: leave it
    return True


def _translate_in_process(build: Path, work: Path, deadline: float, timeout_s: float
                          ) -> tuple[int, str] | None:
    """(exit code, log) of the translator run here; None when it cannot be imported here,
    and the caller runs its script instead. Past `deadline` it is interrupted (main thread)."""
    from treetamp.skeleton import fdtranslate

    code_dir = str(build / "translate") + os.sep
    try:
        log = _until(deadline, code_dir, lambda: fdtranslate.translate_files(
            build / "translate", work / "domain.pddl", work / "problem.pddl", work / "output.sas"))
    except fdtranslate.TranslateFailed as e:
        return e.code, e.log
    except fdtranslate.TranslatorUnavailable:
        return None
    except _Overrun:
        # Its module globals may be half-way through a run: import it afresh next time.
        fdtranslate.reset()
        raise PlannerTimeout(f"top-k planner ran past {timeout_s:.1f} s (translating)") from None
    return 0, log


TICK_S = 0.02     # CPU seconds between deadline checks while the translator runs here


class _Overrun(BaseException):
    """Raised inside the in-process translator past its deadline; a BaseException, so the
    translator's own `except Exception` lets it through."""


def _until(deadline: float, code_dir: str, fn):
    """fn(), interrupted by _Overrun once `deadline` (time.monotonic()) has passed.

    The translator is pure Python, so a signal handler can stop it: SIGVTALRM, every TICK_S
    of the process's CPU time (ITIMER_REAL is the engine's budget alarm), checks the clock.
    It raises only in a frame of the translator's own code (`code_dir`), never inside the
    cleanup around it (fdtranslate's module swap), and at most once. Only the main thread
    receives signals: elsewhere fn() runs to its end, as before."""
    if (not hasattr(signal, "setitimer") or not hasattr(signal, "SIGVTALRM")
            or threading.current_thread() is not threading.main_thread()):
        return fn()
    armed = [True]

    def on_tick(signum, frame):
        if (armed[0] and frame is not None and frame.f_code.co_filename.startswith(code_dir)
                and time.monotonic() >= deadline):
            armed[0] = False
            raise _Overrun()

    previous = signal.signal(signal.SIGVTALRM, on_tick)
    timer = (0.0, 0.0)
    try:
        timer = signal.setitimer(signal.ITIMER_VIRTUAL, TICK_S, TICK_S)
        try:
            return fn()
        finally:
            armed[0] = False
    finally:
        signal.setitimer(signal.ITIMER_VIRTUAL, *timer)
        signal.signal(signal.SIGVTALRM, previous)


def _process(cmd: list[str], cwd: Path, stdin: str | None, deadline: float, timeout_s: float
             ) -> tuple[int, str]:
    import subprocess

    left = deadline - time.monotonic()
    if not left > 0:
        raise PlannerTimeout(f"top-k planner ran past {timeout_s:.1f} s")
    try:
        with open(cwd / stdin) if stdin else open(os.devnull) as fin:
            proc = subprocess.run(cmd, cwd=cwd, stdin=fin, capture_output=True, text=True,
                                  timeout=left)
    except subprocess.TimeoutExpired as e:
        raise PlannerTimeout(f"top-k planner ran past {timeout_s:.1f} s") from e
    return proc.returncode, proc.stdout + proc.stderr
