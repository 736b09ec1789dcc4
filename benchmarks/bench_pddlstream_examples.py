"""PDDLStream's own examples, run unchanged through treetamp.pddlstream, each plan replayed.

    python benchmarks/bench_pddlstream_examples.py --pddlstream /work/peer-src/pddlstream \\
        [--examples continuous_tamp/tight pybullet/pr2 ...] [--seeds 3] [--budget 30]

The PDDLStream tree (caelan/pddlstream, with examples/pybullet/utils checked out at the
commit it pins and examples/pybullet/utils/motion at the commit that pins) is given as a
path; nothing of it is copied here. Every example's own `run.py` is executed as it is: only
its imports change, because `pddlstream` and every `pddlstream.*` module resolve here to
`treetamp.pddlstream` (a meta-path finder, in this process only). NumPy 1 names the
examples use (`np.float`, ...) are aliased here, never in the project.

Each (example, seed) runs in its own process (`random` and `numpy.random` seeded with the
seed), with a process timeout. The solve's own time limit is the example's, capped at
--budget (passed as its `-t` where it has one). Where an example shows its plan (a Tk viewer,
a PyBullet GUI), that function is replaced by a headless replay with the example's own
code (continuous_tamp's `apply_action`, discrete_tamp's `apply_action`, the PyBullet
examples' `post_process`/`apply_commands` in a DIRECT client) and a check of the goal on
the replayed state; every plan is also replayed symbolically against the example's domain
(init, the certified facts, each action's precondition, the goal at the end). "solved"
means a plan within the budget that passes those checks.

--cold gives every process an empty K* answer cache (a first run on a fresh machine); by
default the runs share the user's cache. The PyBullet examples need scipy in the
interpreter running this (pybullet-planning's motion_planners imports it); PDDLStream's
mirror lacks a few mesh blobs, and the Kuka example needs
`models/drake/iiwa_description/meshes/visual/link_7.obj` (../shared/peer/build_pddlstream.sh
puts the collision mesh of the same link there).

The tree used here: caelan/pddlstream 2c7d6f5, examples/pybullet/utils = pybullet-planning
d536384, its motion = motion-planners 5632ff7 (the commits the superproject pins).
"""
from __future__ import annotations

import argparse
import copy
import importlib.abc
import importlib.util
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

RESULT = "BENCH-RESULT "


# -- the redirection: pddlstream.* -> treetamp.pddlstream ----------------------------------------
class _Redirect(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """`pddlstream` and every `pddlstream.X.Y` become a package whose attributes are
    treetamp.pddlstream's (a name it lacks is an ImportError, as a missing name would be)."""

    def __init__(self, target) -> None:
        self.target = target

    def find_spec(self, fullname, path=None, target=None):
        if fullname == "pddlstream" or fullname.startswith("pddlstream."):
            return importlib.util.spec_from_loader(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        module = types.ModuleType(spec.name)
        module.__path__ = []
        target = self.target
        module.__getattr__ = lambda name: getattr(target, name)
        return module

    def exec_module(self, module) -> None:
        pass


def install_redirect():
    from treetamp import pddlstream as ps

    for name in [m for m in sys.modules if m == "pddlstream" or m.startswith("pddlstream.")]:
        del sys.modules[name]
    sys.meta_path.insert(0, _Redirect(ps))
    return ps


def numpy1_aliases() -> None:
    """Names NumPy 2 removed that PDDLStream's examples and pybullet-planning still use."""
    import numpy as np

    aliases = {"float": float, "int": int, "bool": bool, "object": object, "complex": complex,
               "str": str, "long": int, "unicode": str, "float_": np.float64,
               "complex_": np.complex128, "string_": np.bytes_, "unicode_": np.str_,
               "product": np.prod, "cumproduct": np.cumprod, "alltrue": np.all,
               "sometrue": np.any, "NaN": np.nan, "Inf": np.inf, "infty": np.inf,
               "asscalar": lambda a: a.item()}
    for name, value in aliases.items():
        if name not in np.__dict__:
            setattr(np, name, value)


# -- what a run records ------------------------------------------------------------------------------
@dataclass
class Record:
    """The outermost solve call of the example: its problem and what came back."""

    kind: str = ""                  # "pddlstream" or "pddl"
    problem: Any = None
    plan: Any = None
    cost: float = float("inf")
    certificate: Any = None
    seconds: float = 0.0
    max_time: float = 0.0
    calls: int = 0
    captured: dict = field(default_factory=dict)


def patch_solves(ps, rec: Record, budget: float) -> None:
    """Record the example's solve call; its time limit is capped at the budget."""
    depth = [0]

    def wrap(fn, kind):
        def call(*args, **kwargs):
            depth[0] += 1
            try:
                if depth[0] > 1:
                    return fn(*args, **kwargs)
                given = kwargs.get("max_time", float("inf"))
                kwargs["max_time"] = min(budget, float("inf") if given is None else given)
                t = time.perf_counter()
                out = fn(*args, **kwargs)
                rec.seconds = time.perf_counter() - t
                rec.kind, rec.max_time, rec.calls = kind, kwargs["max_time"], rec.calls + 1
                rec.problem = args if kind == "pddl" else (args[0] if args else kwargs["problem"])
                rec.plan, rec.cost = out[0], out[1]
                rec.certificate = out[2] if len(out) > 2 else None
                print(f"[bench] solve returned after {rec.seconds:.3f} s: "
                      f"{'no plan' if rec.plan is None else f'{len(rec.plan)} actions'}", flush=True)
                return out
            finally:
                depth[0] -= 1
        return call

    for name in ("solve", "solve_focused", "solve_incremental"):
        setattr(ps, name, wrap(getattr(ps, name), "pddlstream"))
    ps.solve_from_pddl = wrap(ps.solve_from_pddl, "pddl")


# -- replays with the examples' own code ---------------------------------------------------------------
def close(a, b) -> bool:
    import numpy as np

    return np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), atol=1e-6)


def check_ctamp(rec: Record, mod) -> str:
    """continuous_tamp: primitives.apply_action through the plan, then the goal."""
    from examples.continuous_tamp import primitives as P

    tp = rec.captured["problem"]
    state = copy.deepcopy(tp.initial)
    robot_confs, holding, block_poses = state
    cooked = set()
    for i, (name, args) in enumerate(rec.plan):
        if name == "move":
            r, q1, traj, q2 = args
            if not (close(robot_confs[r], q1) and close(traj[0], q1) and close(traj[-1], q2)):
                return f"action {i} {name}: the trajectory does not start where the robot is"
        elif name in ("pick", "place"):
            r, b, p, g, q = args[:5]
            # idtmp's s-ik gives inverse_kin, run.py's the approach configuration before it
            if not close(robot_confs[r], q) or not (close(P.inverse_kin(p, g), q)
                                                    or close(P.inverse_kin_fn(b, p, g)[0], q)):
                return f"action {i} {name}: the robot is not at the grasp's configuration"
            if name == "pick" and (b not in block_poses or not close(block_poses[b], p) or r in holding):
                return f"action {i} pick: {b} is not at that pose or the hand is full"
            if name == "place":
                if holding.get(r, (None,))[0] != b:
                    return f"action {i} place: {r} does not hold {b}"
                for b2, p2 in block_poses.items():
                    if P.collision_test(b, p, b2, p2):
                        return f"action {i} place: {b} collides with {b2}"
        elif name == "cook":
            b, s = args
            if b not in block_poses or not P.interval_contains(tp.regions[s], P.get_block_interval(b, block_poses[b])):
                return f"action {i} cook: {b} is not on {s}"
            cooked.add(b)
            continue
        for state in P.apply_action(state, (name, args)):
            pass
    for b, r in tp.goal_regions.items():
        if b not in block_poses:
            return f"{b} is not placed at the end"
        if not isinstance(r, (str, list, tuple)):
            if not close(block_poses[b], r):
                return f"{b} is not at its goal pose"
            continue
        regions = [r] if isinstance(r, str) else list(r)
        if not any(P.interval_contains(tp.regions[x], P.get_block_interval(b, block_poses[b])) for x in regions):
            return f"{b} is not in {regions}"
    if tp.goal_conf is not None:
        for r, q in tp.initial.robot_confs.items():
            if not close(robot_confs[r], q):
                return f"{r} is not back at its initial configuration"
    missing = set(tp.goal_cooked) - cooked
    return f"not cooked: {sorted(missing)}" if missing else ""


def check_unfactored(rec: Record, mod) -> str:
    """unfactored: every action's first state is the one before, the forward functions
    agree, and the example's own goal test holds in the last state."""
    tp = rec.captured["problem"]
    state = tp.initial
    forward = {"move": mod.move_fn, "pick": mod.pick_fn, "place": mod.place_fn}
    for i, (name, args) in enumerate(rec.plan):
        if args[0] is not state:
            return f"action {i} {name} does not start in the state before it"
        got = forward[name](*args[:-1])
        if got is None:
            return f"action {i} {name}: the example's forward function refuses it"
        state = args[-1]
    return "" if mod.get_goal_test(tp)(state) else "the goal test fails in the last state"


def check_rmmp(rec: Record, mod) -> str:
    """rmmp: modes and configurations chain from the initial ones; the example's goal test."""
    tp = rec.captured["problem"]
    init = {f[0]: f for f in rec.problem.init}
    mode, conf = init["AtMode"][1], init["AtConf"][1]
    for i, (name, args) in enumerate(rec.plan):
        if name == "move":
            m, q1, q2, t = args
            if m is not mode or q1 is not conf or t[0] is not q1 or t[-1] is not q2:
                return f"action {i} move does not continue from the mode and configuration before it"
            conf = q2
        else:
            m1, m2, q = args
            if m1 is not mode or q is not conf:
                return f"action {i} switch does not start from the mode and configuration before it"
            mode = m2
    return "" if mod.test_goal_state(tp)(mode, conf) else "the example's goal test fails at the end"


def check_discrete(rec: Record, mod) -> str:
    """discrete_tamp (and push): discrete_tamp.run.apply_action through the plan."""
    from examples.discrete_tamp import primitives as P
    from examples.discrete_tamp import run as R

    tp = rec.captured["problem"]
    state = copy.deepcopy(tp.initial)
    for i, action in enumerate(rec.plan):
        name, args = action
        conf, holding, poses = state
        if name == "move" and not close(args[0], conf):
            return f"action {i} move does not start at the robot's configuration"
        if name == "pick" and (holding is not None or not close(poses.get(args[0], [1e9, 1e9]), args[1])):
            return f"action {i} pick: {args[0]} is not at that pose or the hand is full"
        if name == "place" and (holding != args[0] or any(P.collision_test(args[1], p) for p in poses.values())):
            return f"action {i} place: not held, or the pose is taken"
        if name == "push":
            b, p1, q1, p2, q2 = args
            if not (close(poses[b], p1) and close(conf, q1)):
                return f"action {i} push: {b} or the robot is not where the push starts"
            if any(P.collision_test(p2, p) for o, p in poses.items() if o != b):
                return f"action {i} push: {p2} is taken"
        state = R.apply_action(state, action)
    for b, p in tp.goal_poses.items():
        if not close(state.block_poses[b], p):
            return f"{b} is not at its goal pose"
    return ""


def check_pybullet(rec: Record, mod) -> str:
    """kuka, pr2, tamp: the example's own execution ran headless (see prepare); goals."""
    return rec.captured.get("execution", "the plan was not executed")


# -- the symbolic replay: init + certified facts, preconditions, the goal ---------------------------
def check_symbolic(rec: Record) -> str:
    from treetamp.lang.pddl import parse_domain, parse_problem
    from treetamp.lang.semantics import FactIndex, Objects, applicable, derive, fact, holds, successor

    if rec.kind == "pddl":
        domain = parse_domain(rec.problem[0])
        pddl = parse_problem(rec.problem[1], domain)
        facts = FactIndex(fact(a) for a in pddl.init)
        objects = Objects(domain.constants + pddl.objects, domain.types)
        goal, names = pddl.goal, (lambda v: str(v).lower())
    else:
        from treetamp.pddlstream import to_engine

        problem = rec.problem
        engine = to_engine(problem)
        domain, table = engine.domain, engine.table
        names = table.name
        extra = [f for f in rec.certificate.all_facts if f and f[0] not in ("=", "not")]
        facts = FactIndex(fact(a) for a in engine.pddl.init)
        for f in extra:
            pred = str(f[0]).lower()
            if pred in domain.predicates or any(pred == s for s in _stream_predicates(engine)):
                facts.add((pred,) + tuple(names(x) for x in f[1:]))
        _close_under_rules(facts, engine.streams.rules)
        objects = Objects(domain.constants + tuple(_params(table)), domain.types)
        goal = engine.pddl.goal
    for i, (name, args) in enumerate(rec.plan):
        ground = tuple(names(a) for a in args)
        if not applicable(domain, name.lower(), ground, facts, objects):
            return f"action {i} ({name} ...) is not applicable in the symbolic replay"
        facts = successor(domain, name.lower(), ground, facts, objects)
    if not holds(goal, derive(domain.axioms, facts, objects), objects, {}):
        return "the goal does not hold after the symbolic replay"
    return ""


def _close_under_rules(facts, rules) -> None:
    """The stream file's (:rule ...)s: facts implied by facts, no computation."""
    from treetamp.lang.semantics import fact, match

    changed = True
    while changed:
        changed = False
        for r in rules:
            for m in list(match(r.domain, facts)):
                for a in r.certified:
                    changed |= facts.add(fact(a, m))


def _stream_predicates(engine) -> set:
    return set(engine.streams.predicate_arities())


def _params(table):
    from treetamp.lang.ast import Param

    return [Param(n) for n in table.names()]


# -- the examples ---------------------------------------------------------------------------------------
def _capture(rec: Record, key: str, index: int = 0) -> Callable:
    def shown(*args, **kwargs):          # the example's viewer: keep what it was shown
        rec.captured[key] = args[index]
    return shown


def prepare_ctamp(mod, rec, budget):
    mod.display_plan = _capture(rec, "problem")


def prepare_step(mod, rec, budget):
    mod.step_plan = _capture(rec, "problem")


def prepare_rmmp(mod, rec, budget):
    mod.display_rmmp_plan = _capture(rec, "problem")


def prepare_discrete(mod, rec, budget):
    mod.apply_plan = _capture(rec, "problem")


def prepare_pybullet(mod, rec, budget):
    """The examples execute their plan only with a GUI: say there is one, answer its prompts,
    run the commands without pausing, and check the goal before it disconnects."""
    from examples.pybullet.utils.pybullet_tools import utils as U

    noop = lambda *a, **k: None  # noqa: E731
    mod.has_gui = lambda *a, **k: True
    for name in ("wait_for_user", "wait_if_gui"):
        if hasattr(mod, name):
            setattr(mod, name, noop)
    if hasattr(mod, "apply_commands"):
        orig = mod.apply_commands
        mod.apply_commands = lambda state, commands, *a, **k: orig(state, commands, time_step=0)
    if hasattr(mod, "post_process"):
        post = mod.post_process

        def post_process(problem, plan, *a, **k):
            rec.captured["problem"] = problem
            return post(problem, plan, *a, **k)
        mod.post_process = post_process
    if hasattr(mod, "postprocess_plan"):
        pp = mod.postprocess_plan

        def postprocess_plan(plan):
            command = pp(plan)
            rec.captured["command"] = command
            return command
        mod.postprocess_plan = postprocess_plan
    disconnect = mod.disconnect

    def checked_disconnect(*a, **k):
        if rec.plan is not None and "execution" not in rec.captured:
            try:
                rec.captured["execution"] = pybullet_goal(rec, U)
            except Exception as exc:  # noqa: BLE001
                rec.captured["execution"] = f"goal check raised {type(exc).__name__}: {exc}"
        return disconnect(*a, **k)
    mod.disconnect = checked_disconnect


def pybullet_goal(rec: Record, U) -> str:
    """The goal's geometric part on the executed state: the arm/base back where the goal says,
    every On goal's body resting on its surface."""
    goal = rec.problem.goal
    parts = list(goal[1:]) if goal[0] == "and" else [goal]
    for g in parts:
        if g[0] == "exists":
            continue
        head = str(g[0]).lower()
        if head == "atconf":                       # kuka: the arm at its configuration
            conf = g[1]
            if not close(U.get_joint_positions(conf.body, conf.joints), conf.configuration):
                return "the arm is not back at its goal configuration"
        elif head == "atbconf":
            conf = g[1]
            if not close(U.get_joint_positions(conf.body, conf.joints), conf.values):
                return "the base is not at its goal configuration"
        elif head == "on":
            body, surface = g[1], g[2]
            if not U.is_placement(body, surface):
                return f"body {body} is not on {surface} after execution"
    problem = rec.captured.get("problem")
    for ty, s in getattr(problem, "goal_on", ()) or ():
        bodies = [b for b, t in problem.body_types if "?" + t == ty] if str(ty).startswith("?") else [ty]
        if not any(U.is_placement(b, s) for b in bodies):
            return f"no {ty} is on {s} after execution"
    return ""


@dataclass(frozen=True)
class Example:
    module: str
    argv: tuple = ()
    prepare: Callable | None = None
    check: Callable | None = None
    budget_flag: str | None = None     # the example's own time-limit flag


CT = "examples.continuous_tamp.run"
EXAMPLES: dict[str, Example] = {
    **{f"continuous_tamp/{p}": Example(CT, ("-p", p), prepare_ctamp, check_ctamp, "-t")
       for p in ("mirror", "tight", "blocked", "blocked_cost", "dual", "cook")},
    "continuous_tamp/idtmp": Example("examples.continuous_tamp.idtmp.run", (), prepare_step, check_ctamp, "-t"),
    "continuous_tamp/unfactored": Example("examples.continuous_tamp.unfactored.run", (), prepare_step,
                                          check_unfactored),
    "continuous_tamp/rmmp": Example("examples.continuous_tamp.rmmp.run", (), prepare_rmmp, check_rmmp),
    "discrete_tamp": Example("examples.discrete_tamp.run", (), prepare_discrete, check_discrete),
    "discrete_tamp/push": Example("examples.discrete_tamp.push.run", (), prepare_discrete, check_discrete),
    "blocksworld": Example("examples.blocksworld.run"),
    "blocksworld/run_derived": Example("examples.blocksworld.run_derived"),
    "ipc/rovers": Example("examples.ipc.rovers.run"),
    "ipc/satellites": Example("examples.ipc.satellites.run"),
    "advanced/counting": Example("examples.advanced.counting.run"),
    "advanced/defer": Example("examples.advanced.defer.run"),
    "advanced/multi_cost": Example("examples.advanced.multi_cost"),
    "advanced/fluent": Example("examples.advanced.fluent.run"),
    "advanced/adl": Example("examples.advanced.adl.run"),
    "advanced/adl/run_goal": Example("examples.advanced.adl.run_goal"),
    "advanced/wild": Example("examples.advanced.wild.run"),
    "advanced/exogenous": Example("examples.advanced.exogenous.run"),
    "temporal": Example("examples.temporal.run"),
    "pybullet/kuka": Example("examples.pybullet.kuka.run", (), prepare_pybullet, check_pybullet),
    "pybullet/pr2": Example("examples.pybullet.pr2.run", (), prepare_pybullet, check_pybullet),
    "pybullet/tamp": Example("examples.pybullet.tamp.run", (), prepare_pybullet, check_pybullet, "-t"),
}


# -- one run, in this process ------------------------------------------------------------------------
def run_one(tree: str, name: str, seed: int, budget: float) -> dict:
    ex = EXAMPLES[name]
    sys.path.insert(0, tree)
    ps = install_redirect()
    numpy1_aliases()
    import numpy as np

    rec = Record()
    patch_solves(ps, rec, budget)
    random.seed(seed)
    np.random.seed(seed)
    argv = list(ex.argv) + ([ex.budget_flag, str(int(budget))] if ex.budget_flag else [])
    error = ""
    t0 = time.perf_counter()
    try:
        spec = importlib.util.find_spec(ex.module)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[ex.module] = mod
        spec.loader.exec_module(mod)      # defines main(); __name__ is not "__main__"
        if ex.prepare is not None:
            ex.prepare(mod, rec, budget)
        sys.argv = [spec.origin] + argv
        mod.main()
    except BaseException as exc:  # noqa: BLE001 - the example's own failure is a result
        error = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
        if rec.calls == 0:
            traceback.print_exc()
    wall = time.perf_counter() - t0
    checks = []
    if rec.plan is not None:
        for check in ([ex.check] if ex.check else []) + [None]:
            try:
                got = check(rec, sys.modules[ex.module]) if check else check_symbolic(rec)
            except Exception as exc:  # noqa: BLE001
                traceback.print_exc()
                got = f"check raised {type(exc).__name__}: {exc}"
            checks.append(got)
    problems = [c for c in checks if c]
    return {"example": name, "seed": seed, "called": rec.calls > 0,
            "found": rec.plan is not None, "checked": bool(checks) and not problems,
            "check": "; ".join(problems), "seconds": round(rec.seconds, 3),
            "max_time": rec.max_time, "length": None if rec.plan is None else len(rec.plan),
            "cost": None if rec.plan is None else rec.cost,
            "past_budget": rec.calls > 0 and rec.seconds > rec.max_time + 1.0,
            "wall": round(wall, 2), "error": error if (rec.plan is None or not rec.calls) else ""}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pddlstream", required=True, help="a PDDLStream tree (see the docstring)")
    ap.add_argument("--examples", nargs="+", default=list(EXAMPLES), help="names (default: all 27)")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--budget", type=float, default=30.0, help="seconds per solve (the time limit)")
    ap.add_argument("--timeout", type=float, default=None,
                    help="seconds per process (default: budget + 60)")
    ap.add_argument("--cold", action="store_true",
                    help="an empty K* answer cache for every process (a first run on a fresh machine)")
    ap.add_argument("--json", help="write every row here")
    ap.add_argument("--log-dir", help="keep each run's output here")
    ap.add_argument("--one", nargs=2, metavar=("EXAMPLE", "SEED"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    tree = str(Path(args.pddlstream).resolve())
    if args.one:
        os.chdir(tempfile.mkdtemp(prefix="bench-pddlstream-"))   # examples write files here
        row = run_one(tree, args.one[0], int(args.one[1]), args.budget)
        print(RESULT + json.dumps(row), flush=True)
        os._exit(0)        # PyBullet and Tk can hang an orderly exit
    unknown = [e for e in args.examples if e not in EXAMPLES]
    if unknown:
        ap.error(f"unknown examples {unknown}; known: {', '.join(EXAMPLES)}")
    timeout = args.timeout or args.budget + 60
    rows = []
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    for name in args.examples:
        for seed in range(args.seeds):
            cmd = [sys.executable, os.path.abspath(__file__), "--pddlstream", tree, "--budget",
                   str(args.budget), "--one", name, str(seed)]
            t = time.perf_counter()
            cache = tempfile.TemporaryDirectory(prefix="bench-pddlstream-cache-")
            if args.cold:
                env["XDG_CACHE_HOME"] = cache.name
            try:
                out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                                     stdin=subprocess.DEVNULL)
                text = out.stdout + out.stderr
                lines = [ln for ln in out.stdout.splitlines() if ln.startswith(RESULT)]
                row = json.loads(lines[-1][len(RESULT):]) if lines else {
                    "example": name, "seed": seed, "found": False, "checked": False,
                    "error": f"no result (exit {out.returncode}): {text.strip().splitlines()[-1:]}"}
            except subprocess.TimeoutExpired as exc:
                text = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else (exc.stdout or "")
                row = {"example": name, "seed": seed, "found": False, "checked": False,
                       "past_budget": True, "error": f"process killed at {timeout:.0f} s"}
            cache.cleanup()
            row["process_s"] = round(time.perf_counter() - t, 2)
            if args.log_dir:
                Path(args.log_dir).mkdir(parents=True, exist_ok=True)
                (Path(args.log_dir) / f"{name.replace('/', '+')}.{seed}.log").write_text(text)
            rows.append(row)
            ok = "solved" if row.get("checked") else ("PLAN FAILS CHECK" if row.get("found") else "no plan")
            print(f"{name:28s} seed {seed}  {ok:16s} {row.get('seconds', float('nan')):7.2f} s  "
                  f"length {row.get('length')}  {row.get('check') or row.get('error') or ''}"[:240],
                  flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    print("\nsummary (solved = a plan within the budget that passes the checks)")
    solved_all = 0
    for name in args.examples:
        mine = [r for r in rows if r["example"] == name]
        ok = [r for r in mine if r.get("checked") and not r.get("past_budget")]
        times = [r["seconds"] for r in ok]
        over = sum(bool(r.get("past_budget")) for r in mine)
        solved_all += len(ok) == len(mine)
        med = f"median {statistics.median(times):.2f} s" if times else ""
        print(f"  {name:28s} {len(ok)}/{len(mine)} {med}{f'  past budget: {over}' if over else ''}")
    print(f"{solved_all} of {len(args.examples)} examples solved on every seed "
          f"(budget {args.budget:g} s, {args.seeds} seed(s), "
          f"{'cold' if args.cold else 'shared'} K* cache)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
