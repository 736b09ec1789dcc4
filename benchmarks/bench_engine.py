"""Engine overhead per stream call, the callable itself excluded.

    python benchmarks/bench_engine.py [--calls 20000]

Runs StreamMapRunner.run, as the search calls it, on steps of every kind with a callable
that does nothing (a function, a test, a generator draw), on fresh inputs each time (so no
memo answers), and subtracts the time of calling the bare callable the same number of times.
Also the whole search: Expander.new_child per stream step on a chain of transitions.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from treetamp.engine import Function, Generator, Test, make_problem
from treetamp.engine.runner import StreamMapRunner
from treetamp.skeleton.types import StreamStep

DOMAIN = "(define (domain d) (:predicates (P ?x) (Q ?x ?y) (R ?x)) (:action a :parameters (?x) :precondition (R ?x) :effect (P ?x)))"
STREAMS = """(define (stream s)
  (:stream f :inputs (?x) :domain (P ?x) :outputs (?y) :certified (Q ?x ?y))
  (:stream t :inputs (?x) :domain (P ?x) :certified (R ?x))
  (:stream g :inputs (?x) :domain (P ?x) :outputs (?y) :certified (Q ?x ?y)))"""


def nothing(x):
    return (x,)


def test_fn(x):
    return True


def gen(x):
    while True:
        yield (x,)


def per_call(fn, n: int) -> float:
    t = time.perf_counter()
    for i in range(n):
        fn(i)
    return (time.perf_counter() - t) / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    prob = make_problem(DOMAIN, STREAMS, [("P", 0)], ("P", 0),
                        {"f": Function(nothing), "t": Test(test_fn), "g": Generator(gen)})
    n = args.calls
    inputs = [np.array([float(i)]) for i in range(n)]   # unhashable values, as poses are
    for name, kind_fn, bare in (("function", "f", nothing), ("test", "t", test_fn), ("generator draw", "g", None)):
        over = []
        for _ in range(args.rounds):
            runner = StreamMapRunner(prob)
            step = StreamStep(kind_fn, ("#x",), ("#y",) if kind_fn != "t" else ())
            state = runner.root_state()
            t = time.perf_counter()
            for x in inputs:
                runner.run(step, {"#x": x}, 0, state, None)
            total = (time.perf_counter() - t) / n
            if bare is None:
                g = [gen(x) for x in inputs[:1000]]
                t = time.perf_counter()
                for it in g:
                    next(it)
                callee = (time.perf_counter() - t) / 1000 + per_call(gen, 1000)
            else:
                callee = per_call(bare, n)
            over.append(total - callee)
        print(f"{name:15s} engine overhead per call: median {statistics.median(over) * 1e6:.2f} us "
              f"(rounds: {', '.join(f'{o * 1e6:.2f}' for o in over)})")
    # The same function steps through the search's Expander._run (what NEW-CHILD calls per
    # step: the unbound-input check, the rng handed to the runner, the exception guard).
    from treetamp.search.config import SearchConfig
    from treetamp.search.expand import Expander
    from treetamp.search.failures import FailureLog
    from treetamp.search.policies import RandomPolicy

    over = []
    for _ in range(args.rounds):
        runner = StreamMapRunner(prob)
        ex = Expander(runner, RandomPolicy(), np.random.default_rng(0), SearchConfig(), FailureLog(10))
        step = StreamStep("f", ("#x",), ("#y",))
        state = runner.root_state()
        t = time.perf_counter()
        for x in inputs:
            ex._run(step, {"#x": x}, None, state)
        over.append((time.perf_counter() - t) / n - per_call(nothing, n))
    print(f"{'search + runner':15s} engine overhead per call: median {statistics.median(over) * 1e6:.2f} us "
          f"(rounds: {', '.join(f'{o * 1e6:.2f}' for o in over)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
