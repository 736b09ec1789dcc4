"""Fixed cost of skeletons per solve: where a K* call spends its time, and old vs new code.

Run: .venv/bin/python benchmarks/bench_kstar.py [--old /work/baseline/src] [--breakdown]
        [--family open --count 20 --seed 0] [--cold N] [--warm N] [--passes P] [--placing]

Each timed solve does what solve() does between its `t_load` and `t_skel`: import
generate_skeletons, load the pick domain and streams, parse the scene's problem, generate
k=10 skeletons. Scenes come from generate_scenes(family, count, seed).

- cold: a fresh process per solve with an empty cache dir (XDG_CACHE_HOME), one solve each;
  "new, disk cache filled" is a fresh process whose cache dir an earlier run filled.
- warm: one process solves every scene `passes` times, as a bench worker does; the new code
  reuses answers in memory when scenes pose the same symbolic problem ("new, cache off" sets
  TREETAMP_NO_CACHE=1 and shows the in-process translator alone).
Old (--old: a src dir run via PYTHONPATH) and new runs are interleaved; medians are quoted.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"


def _solve_times(family: str, count: int, seed: int, only: int | None, passes: int,
                 placing: bool, k: int) -> list[float]:
    """Worker side: per-solve skeleton seconds, in the treetamp that PYTHONPATH selects."""
    from treetamp.lang.pddl import load_domain, parse_problem
    from treetamp.lang.streams import load_streams
    from treetamp.planner import DATA, scene_problem_text
    from treetamp.world.generate import generate_scenes

    specs = generate_scenes(family, count, seed)
    if only is not None:
        specs = [specs[only % len(specs)]]
    times = []
    for _ in range(passes):
        for spec in specs:
            t = time.perf_counter()
            # The lines of solve() that make skeletons.
            from treetamp.skeleton.generate import generate_skeletons
            domain = load_domain(DATA / "pick_domain.pddl")
            sfile = load_streams(DATA / "pick_stream.pddl", domain)
            problem = parse_problem(scene_problem_text(spec, placing), domain,
                                    f"{spec.name} (goal)", sfile)
            generate_skeletons(domain, sfile, problem, k=k)
            times.append(time.perf_counter() - t)
    return times


def _worker(src: str, args, only: int | None, passes: int, cache_home: str,
            no_cache: bool = False) -> list[float]:
    env = {**os.environ, "PYTHONPATH": src, "XDG_CACHE_HOME": cache_home}
    env.pop("TREETAMP_NO_CACHE", None)
    if no_cache:
        env["TREETAMP_NO_CACHE"] = "1"
    cmd = [sys.executable, __file__, "--worker", "--family", args.family, "--count",
           str(args.count), "--seed", str(args.seed), "--passes", str(passes), "-k", str(args.k)]
    cmd += ["--only", str(only)] if only is not None else []
    cmd += ["--placing"] if args.placing else []
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def _line(label: str, xs: list[float], ref: float | None = None) -> str:
    med = statistics.median(xs)
    ratio = f"  = {med / ref:.2f} x old" if ref else ""
    return (f"  {label:<32} median {med * 1e3:7.1f} ms  (min {min(xs) * 1e3:6.1f}, "
            f"max {max(xs) * 1e3:6.1f}, n={len(xs)}){ratio}")


def compare(args) -> None:
    variants = [("new", str(SRC))] + ([("old", args.old)] if args.old else [])
    print(f"scenes: generate_scenes({args.family!r}, {args.count}, {args.seed}), k={args.k}, "
          f"placing={args.placing}; new = {SRC}" + (f", old = {args.old}" if args.old else ""))
    with tempfile.TemporaryDirectory(prefix="bench-kstar-") as tmp:
        filled = str(Path(tmp) / "filled")
        cold: dict[str, list[float]] = {}
        for i in range(args.cold):
            order = variants if i % 2 == 0 else variants[::-1]
            for name, src in order:
                empty = tempfile.mkdtemp(dir=tmp)
                cold.setdefault(name, []).extend(_worker(src, args, i, 1, empty))
            # The same scene once more in a fresh process, its answer now on disk.
            _worker(str(SRC), args, i, 1, filled)
            cold.setdefault("new, disk cache filled", []).extend(
                _worker(str(SRC), args, i, 1, filled))
        warm: dict[str, list[float]] = {}
        wvariants = variants + [("new, cache off", str(SRC))]
        for r in range(args.warm):
            for name, src in (wvariants if r % 2 == 0 else wvariants[::-1]):
                warm.setdefault(name, []).extend(_worker(
                    src, args, None, args.passes, tempfile.mkdtemp(dir=tmp),
                    no_cache=name.endswith("cache off")))
    for title, table in ((f"cold: fresh process, empty cache, one solve ({args.cold} scenes)",
                          cold),
                         (f"warm: one process, {args.count} scenes x {args.passes} passes, "
                          f"{args.warm} processes", warm)):
        print(title)
        ref = statistics.median(table["old"]) if "old" in table else None
        for name, xs in table.items():
            print(_line(name, xs, ref if name != "old" else None))


def breakdown(args) -> None:
    """Where one K* call spends its time: the old subprocess steps, then the new ones."""
    from treetamp.lang.pddl import load_domain, parse_problem
    from treetamp.lang.streams import load_streams
    from treetamp.lang.writer import NameMap, domain_to_pddl, problem_to_pddl
    from treetamp.planner import DATA, scene_problem_text
    from treetamp.skeleton import kstar
    from treetamp.skeleton.fdtranslate import translate_files
    from treetamp.skeleton.generate import PROBLEM_NAME
    from treetamp.skeleton.goalform import guard_goal
    from treetamp.skeleton.instantiate import instantiate, optimistic_problem
    from treetamp.skeleton.plans import SkeletonBuilder
    from treetamp.world.generate import generate_scenes

    build, reps = kstar._build_dir(), args.repeats

    def med(f) -> float:
        return statistics.median(_timed(f, reps)) * 1e3

    py = sys.executable
    print(f"process costs (median of {reps}):")
    print(f"  python -c pass                 {med(lambda: _run([py, '-c', 'pass'])):6.1f} ms")
    imp = (f"import sys,time; t=time.perf_counter(); sys.argv=['t','d','p']; "
           f"sys.path.insert(0,{str(build / 'translate')!r}); import translate; "
           "print(time.perf_counter()-t)")
    imports = [float(_run([py, "-B", "-c", imp])) for _ in range(reps)]
    print(f"  translator imports (in it)     {statistics.median(imports) * 1e3:6.1f} ms")
    load = ("import time; from pathlib import Path; from treetamp.skeleton import fdtranslate;"
            f" t=time.perf_counter(); fdtranslate._Translator(Path({str(build / 'translate')!r}));"
            " print(time.perf_counter()-t)")
    loads = [float(_run([py, "-c", load], env={**os.environ, "PYTHONPATH": str(SRC)}))
             for _ in range(reps)]
    print(f"  in-process translator load     {statistics.median(loads) * 1e3:6.1f} ms"
          " (once per process)")
    print(f"  downward --version             {med(lambda: _run([str(build / 'downward'), '--version'])):6.1f} ms")
    domain = load_domain(DATA / "pick_domain.pddl")
    sfile = load_streams(DATA / "pick_stream.pddl", domain)
    specs = {len(s.boxes): s for s in generate_scenes("cluttered", 10, 0)
             + generate_scenes("blocked", 20, 0) + generate_scenes("open", 20, 0)}
    print(f"one K* call, k={args.k}, placing={args.placing} (median of {reps}, ms):")
    print("  boxes  inst+guard  write  | translate.py proc  | in-proc translate  "
          "downward proc (its total, search)  build")
    for n in sorted(b for b in specs if b in (2, 3, 6, 12)):
        problem = parse_problem(scene_problem_text(specs[n], args.placing), domain, "p", sfile)

        def prepare():
            opt = instantiate(domain, sfile, problem)
            g, op = guard_goal(domain, optimistic_problem(problem, opt))
            return opt, g, op

        opt, guarded, oproblem = prepare()
        names = NameMap()
        def texts() -> tuple[str, str]:
            return (domain_to_pddl(guarded, names, {"ManipCost": 1}),
                    problem_to_pddl(replace(oproblem, name=PROBLEM_NAME), guarded, names))

        dom, prob = texts()
        with tempfile.TemporaryDirectory() as tmp:
            w = Path(tmp)
            (w / "d.pddl").write_text(dom)
            (w / "p.pddl").write_text(prob)
            tr_cmd = [py, "-B", str(build / "translate" / "translate.py"), "d.pddl", "p.pddl",
                      "--sas-file", "o.sas"]
            t_proc = med(lambda: _run(tr_cmd, cwd=w))
            t_in = med(lambda: translate_files(build / "translate", w / "d.pddl", w / "p.pddl",
                                               w / "o.sas"))
            search = (f"kstar({kstar.DEFAULT_HEURISTIC}, k={args.k}, find_unordered_plans=false,"
                      " dump_plan_files=false, json_file_to_dump=plans.json)")
            logs: list[str] = []
            t_dw = med(lambda: logs.append(_run([str(build / "downward"), "--search", search],
                                                cwd=w, stdin=w / "o.sas")))
            s_time, total = (_reported(logs[-1], what) for what in ("Search time:",
                                                                      "Total time:"))
        result = kstar.top_k_subprocess(dom, prob, args.k)

        def build_all():
            b = SkeletonBuilder(domain, sfile, problem, opt)
            for plan in result.plans:
                b.build([tuple(names.reverse(x) for x in a) for a in plan.actions], plan.cost, 0)

        print(f"  {n:5d}  {med(prepare):10.1f}  {med(texts):5.1f}  | {t_proc:17.1f}  | "
              f"{t_in:17.1f}  {t_dw:13.1f} ({total * 1e3:5.1f}, {s_time * 1e3:5.1f})  "
              f"{med(build_all):5.1f}")


def _reported(log: str, what: str) -> float:
    """A time downward prints, e.g. `[t=0.002s, 10648 KB] Search time: 0.0005s`."""
    return [float(line.split(what)[1].strip().rstrip("s")) for line in log.splitlines()
            if what in line][0]


def _timed(f, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return out


def _run(cmd: list[str], cwd: Path | None = None, stdin: Path | None = None,
         env: dict[str, str] | None = None) -> str:
    with open(stdin) if stdin else open(os.devnull) as f:
        return subprocess.run(cmd, cwd=cwd, stdin=f, capture_output=True, text=True,
                              env=env).stdout


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", help="src dir of the old code (run with PYTHONPATH set)")
    ap.add_argument("--breakdown", action="store_true", help="only the per-step breakdown")
    ap.add_argument("--family", default="open")
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cold", type=int, default=10, help="fresh-process solves per variant")
    ap.add_argument("--warm", type=int, default=2, help="warm processes per variant")
    ap.add_argument("--passes", type=int, default=3, help="passes over the scenes per process")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--placing", action="store_true", help="with Placeable facts (place skeletons)")
    ap.add_argument("-k", type=int, default=10)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--only", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(_solve_times(args.family, args.count, args.seed, args.only,
                                      args.passes, args.placing, args.k)))
    elif args.breakdown:
        breakdown(args)
    else:
        compare(args)


if __name__ == "__main__":
    main()
