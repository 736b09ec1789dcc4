"""What one trial is, how its seed is chosen, and the one row it leaves in trials.csv.

A trial is (scene, policy, repeat). Its seed depends on (scene, repeat) only, so every
policy meets the same seeds on the same scene, on any backend and any machine. The trial
function is injectable (`trial_fn(trial, settings) -> dict of measured columns`) so that
the runners can be tested without the simulator; the default calls `planner.solve`.
"""
from __future__ import annotations

import hashlib
import os
import socket
import time
import traceback
from dataclasses import asdict, dataclass
from typing import Any, Callable, Iterable, Mapping

# The columns of trials.csv, in order. The first 14 are the contract; the rest help
# explain a result (where the time went, why it stopped, which worker ran it).
COLUMNS: tuple[str, ...] = (
    "scene", "family", "policy", "repeat", "seed", "solved", "validated",
    "time_total_s", "time_search_s", "iterations", "nodes", "skeletons", "ik_calls", "failure",
    "time_load_s", "time_skeleton_s", "time_validate_s", "skeletons_opened", "collision_checks",
    "stop_reason", "error", "scene_file", "worker", "finished_at", "removable",
)
# Columns that must agree between two runs of the same trial (same seed), whatever the
# backend or the machine: everything but times and where/when it ran.
DETERMINISTIC: tuple[str, ...] = (
    "scene", "family", "policy", "repeat", "seed", "solved", "validated", "iterations", "nodes",
    "skeletons", "ik_calls", "failure", "skeletons_opened", "collision_checks", "stop_reason",
)
# stop_reason values written by the bench itself (the planner writes solved/time/exhausted/...).
ERROR, CRASH, TIMEOUT = "error", "crash", "timeout"
BENCH_FAILURES = (ERROR, CRASH, TIMEOUT)

TrialKey = tuple[str, str, int]          # (scene, policy, repeat)


@dataclass(frozen=True)
class SceneRef:
    """A scene to benchmark: its unique name, its family and what `solve` loads (a path)."""

    name: str
    family: str
    path: str


@dataclass(frozen=True)
class Trial:
    scene: str
    family: str
    path: str
    policy: str
    repeat: int
    seed: int

    @property
    def key(self) -> TrialKey:
        return (self.scene, self.policy, self.repeat)


@dataclass(frozen=True)
class TrialSettings:
    """What every trial of a run shares."""

    time_limit: float = 60.0
    k: int = 10

    def to_json(self) -> dict:
        return asdict(self)


TrialFn = Callable[[Trial, TrialSettings], Mapping[str, Any]]


def trial_seed(scene: str, repeat: int) -> int:
    """A stable 32-bit seed from (scene name, repeat): sha256, not hash() (salted per process)."""
    digest = hashlib.sha256(f"{scene}\x00{repeat}".encode()).digest()
    return int.from_bytes(digest[:4], "big")


def plan_trials(scenes: Iterable[SceneRef], policies: Iterable[str], repeats: int) -> list[Trial]:
    """Every (scene, repeat, policy). Policies are innermost so that both policies of a
    trial run close together in time: load on a shared machine drifts, and a paired
    comparison should see the same drift on both sides."""
    policies = list(policies)
    return [Trial(s.name, s.family, s.path, p, r, trial_seed(s.name, r))
            for s in scenes for r in range(repeats) for p in policies]


def row_key(row: Mapping[str, Any]) -> TrialKey:
    return (str(row["scene"]), str(row["policy"]), int(row["repeat"]))


def format_failure(failure: Mapping[str, Mapping[str, int]]) -> str:
    """{stream: {reason: n}} as one sorted, greppable cell: 'stream:reason=n; ...'."""
    return "; ".join(f"{s}:{r}={n}" for s, reasons in sorted(failure.items())
                     for r, n in sorted(reasons.items()))


def parse_failure(cell: str) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for part in filter(None, (p.strip() for p in (cell or "").split(";"))):
        where, _, n = part.rpartition("=")
        stream, _, reason = where.partition(":")
        out.setdefault(stream, {})[reason] = int(n)
    return out


def warm_up() -> None:
    """Import what solve imports lazily, once per worker process, before the first trial,
    so that the first trial's time is not an import's time. PyBullet's import prints its
    build date on the C-level stderr of every worker: silenced here, stderr stays open."""
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import treetamp.planner  # noqa: F401
        import treetamp.session  # noqa: F401
        import treetamp.search.mcts  # noqa: F401
        import treetamp.skeleton.generate  # noqa: F401
        import treetamp.streams.pick  # noqa: F401
        import treetamp.world.scenario  # noqa: F401
        import treetamp.world.sim  # noqa: F401
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


_SESSION = None


def _session():
    """One planning session per worker process: scenes after the first reuse its simulator."""
    global _SESSION
    if _SESSION is None:
        from treetamp.session import Session

        _SESSION = Session()
    return _SESSION


def solve_trial(trial: Trial, settings: TrialSettings) -> dict[str, Any]:
    """The default trial: a solve of the scene file in this worker's session; time counts
    from loading the scene to the plan (time_s.total: load, skeletons and search, no replay
    check). Same plan as a fresh `planner.solve`."""
    r = _session().solve(trial.path, policy=trial.policy, seed=trial.seed,
                         time_limit=settings.time_limit, k=settings.k)
    t, st = r.time_s, r.stats
    return {
        "solved": r.solved, "validated": r.validated,
        "time_total_s": t.get("total", 0.0), "time_search_s": t.get("search", 0.0),
        "time_load_s": t.get("load", 0.0), "time_skeleton_s": t.get("skeleton", 0.0),
        "time_validate_s": t.get("validate", 0.0),
        "iterations": st.get("iterations", 0), "nodes": st.get("nodes", 0),
        "skeletons": st.get("skeletons", 0), "skeletons_opened": st.get("skeletons_opened", 0),
        "ik_calls": st.get("ik_calls", 0), "collision_checks": st.get("collision_checks", 0),
        "failure": format_failure(r.failure), "stop_reason": r.stop_reason,
        "removable": st.get("removable", 0),
    }


def _identity(trial: Trial) -> dict[str, Any]:
    return {"scene": trial.scene, "family": trial.family, "policy": trial.policy,
            "repeat": trial.repeat, "seed": trial.seed, "scene_file": trial.path,
            "worker": f"{socket.gethostname()}:{os.getpid()}",
            "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def failed_row(trial: Trial, stop_reason: str, error: str, elapsed: float = 0.0,
               worker: str | None = None) -> dict[str, Any]:
    """The row of a trial that did not get to report: an exception, a dead worker, a hang."""
    row = {c: "" for c in COLUMNS}
    row.update(_identity(trial))
    row.update(solved=False, validated=False, time_total_s=round(elapsed, 4), time_search_s=0.0,
               iterations=0, nodes=0, skeletons=0, ik_calls=0, skeletons_opened=0,
               collision_checks=0, stop_reason=stop_reason, error=error)
    if worker is not None:
        row["worker"] = worker
    return row


def run_trial(trial_fn: TrialFn, trial: Trial, settings: TrialSettings) -> dict[str, Any]:
    """One complete row, whatever happens inside: an exception becomes a failed row with
    its message (a bad trial must not stop the run)."""
    t0 = time.perf_counter()
    try:
        measured = dict(trial_fn(trial, settings))
    except Exception as exc:      # noqa: BLE001 - recorded, the run goes on
        if _is_input_error(exc):           # the planner's own message, without "<file>: error:"
            msg = f"{type(exc).__name__}: {exc.message}"  # type: ignore[attr-defined]
        else:
            msg = f"{type(exc).__name__}: {exc}"
        if not _is_input_error(exc):    # a bug: keep where it happened, on one line
            tb = traceback.extract_tb(exc.__traceback__)[-1:]
            msg += "".join(f" (at {f.filename}:{f.lineno} in {f.name})" for f in tb)
        return failed_row(trial, ERROR, msg, time.perf_counter() - t0)
    row = {c: "" for c in COLUMNS}
    row.update(_identity(trial))
    row.update({k: v for k, v in measured.items() if k in COLUMNS and k not in _IDENTITY})
    return row


_IDENTITY = ("scene", "family", "policy", "repeat", "seed", "scene_file")


def _is_input_error(exc: BaseException) -> bool:
    from treetamp.errors import InputError

    return isinstance(exc, InputError)
