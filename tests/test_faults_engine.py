"""Faults of the engine API (issue 21, items 4 and 7): budgets kept whatever the streams do,
limits checked before any work, stream outputs checked against their declared count, the
stream map checked both ways, and the global generators under threads."""
from __future__ import annotations

import math
import random
import signal
import threading
import time
import warnings

import numpy as np
import pytest

from treetamp import pddlstream as ps
from treetamp.engine import Function, Generator, ListFn, make_problem, solve
from treetamp.engine.budget import Budget, SolveArgumentError
from treetamp.engine.globalrng import GlobalRandomWarning
from treetamp.errors import InputError

DOMAIN = """
(define (domain tiny)
  (:requirements :strips)
  (:predicates (Block ?b) (Spot ?b ?p) (Ok ?b ?p) (Pair ?b ?p ?q) (Placed ?b))
  (:action place :parameters (?b ?p)
    :precondition (and (Block ?b) (Spot ?b ?p) (Ok ?b ?p))
    :effect (Placed ?b)))
"""
STREAMS = """
(define (stream tiny)
  (:stream spot :inputs (?b) :domain (Block ?b) :outputs (?p) :certified (Spot ?b ?p))
  (:stream ok :inputs (?b ?p) :domain (Spot ?b ?p) :certified (Ok ?b ?p)))
"""
PAIR_DOMAIN = DOMAIN.replace("(:action place", """(:action place2 :parameters (?b ?p ?q)
    :precondition (and (Block ?b) (Pair ?b ?p ?q)) :effect (Placed ?b))
  (:action place""")
PAIR_STREAMS = STREAMS.replace("(:stream ok", """(:stream pair :inputs (?b) :domain (Block ?b)
    :outputs (?p ?q) :certified (Pair ?b ?p ?q))
  (:stream ok""")


def tiny(spot, ok=lambda b, p: True, **more):
    return make_problem(DOMAIN, STREAMS, [("Block", "a")], ("Placed", "a"),
                        {"spot": spot, "ok": ok, **more})


def spot_draws(b):
    for x in range(1000):
        yield (x,)


# -- item 4: budgets ---------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, name", [
    ({"k": 0}, "k"), ({"k": -3}, "k"), ({"k": 2.5}, "k"), ({"time_limit": math.nan}, "time_limit"),
    ({"time_limit": math.inf}, "time_limit"), ({"time_limit": 0}, "time_limit"),
    ({"time_limit": -1}, "time_limit"), ({"time_limit": "5"}, "time_limit"),
    ({"seed": -1}, "seed"), ({"max_k": 0}, "max_k"), ({"max_levels": -1}, "max_levels")])
def test_limits_out_of_range_are_refused_before_any_work(kwargs, name):
    calls = []
    prob = tiny(Function(lambda b: calls.append(b) or (1,)), ok=lambda b, p: calls.append(p) or True)
    t = time.perf_counter()
    with pytest.raises(SolveArgumentError, match=rf"^<solve>: error: {name} must be") as err:
        solve(prob, **{"time_limit": 5, **kwargs})
    assert isinstance(err.value, InputError) and isinstance(err.value, ValueError)
    assert calls == [] and time.perf_counter() - t < 0.5


def test_pddlstream_solve_refuses_a_nan_time_limit():
    prob = ps.PDDLProblem(DOMAIN, {}, STREAMS, {"spot": ps.from_gen_fn(spot_draws),
                                                "ok": ps.from_test(lambda b, p: True)},
                          [("Block", "a")], ("Placed", "a"))
    with pytest.raises(ValueError, match="time_limit"):
        ps.solve(prob, max_time=math.nan)


def test_a_test_that_overruns_is_interrupted_at_the_time_limit():
    def ok(b, p):
        time.sleep(30)
        return True

    t = time.perf_counter()
    sol = solve(tiny(Generator(spot_draws), ok), seed=0, time_limit=1.5)
    took = time.perf_counter() - t
    assert not sol.solved and sol.stop_reason == "time"
    assert took < 1.5 + 1.0, took
    assert sol.failures["ok"] == {"timeout": 1}
    rec = [f for f in sol.result.failure_records if f.reason == "timeout"]
    assert rec and rec[0].step == "ok" and "interrupted at the time limit" in rec[0].detail
    assert signal.getsignal(signal.SIGALRM) is signal.SIG_DFL
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_a_generator_that_never_yields_is_stopped_and_the_interrupt_is_sent_again():
    swallowed = []

    def spot(b):
        while True:                     # busy, never yields
            try:
                while True:
                    pass
            except Exception:           # noqa: BLE001 - the interrupt is no Exception
                pass
            except BaseException:       # a bare except: the interrupt comes again
                swallowed.append(time.perf_counter())
                if len(swallowed) == 3:
                    raise
        yield (0,)

    t = time.perf_counter()
    sol = solve(tiny(Generator(spot)), seed=0, time_limit=1.0)
    assert time.perf_counter() - t < 1.0 + 1.0
    assert not sol.solved and sol.failures["spot"] == {"timeout": 1}
    assert len(swallowed) == 3 and 0.08 < swallowed[2] - swallowed[0] < 0.5    # every 50 ms


def test_a_blocking_c_function_as_the_stream_is_interrupted_too():
    # time.sleep itself is the stream (no Python frame of its own): the alarm lands in the
    # guard's frame while the call runs, and still ends it.
    prob = make_problem(DOMAIN, STREAMS, [("Block", 30)], ("Placed", 30),
                        {"spot": Function(time.sleep), "ok": lambda b, p: True})
    t = time.perf_counter()
    sol = solve(prob, seed=0, time_limit=1.0)
    assert time.perf_counter() - t < 1.0 + 1.0
    assert sol.failures["spot"] == {"timeout": 1}


def test_an_earlier_timer_and_handler_are_kept_and_put_back():
    fired = []
    previous = signal.signal(signal.SIGALRM, lambda s, f: fired.append(time.perf_counter()))
    try:
        t = time.perf_counter()
        signal.setitimer(signal.ITIMER_REAL, 0.4)      # fires during the solve
        sol = solve(tiny(Generator(spot_draws), lambda b, p: time.sleep(30)), seed=0, time_limit=1.2)
        assert time.perf_counter() - t < 1.2 + 1.0
        assert sol.failures["ok"] == {"timeout": 1}
        assert len(fired) == 1 and 0.35 < fired[0] - t < 1.0
        signal.setitimer(signal.ITIMER_REAL, 20.0)     # still running after the solve
        solve(tiny(Generator(spot_draws)), seed=0, time_limit=5)
        left, _ = signal.getitimer(signal.ITIMER_REAL)
        assert 15.0 < left < 20.0
        assert signal.getsignal(signal.SIGALRM) is not previous and len(fired) == 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def test_a_solve_inside_a_stream_cannot_outlast_the_outer_budget():
    def hangs(b):
        while True:
            pass
        yield (0,)

    inner_stops = []

    def ok(b, p):                        # a stream that plans with a budget of its own
        inner = solve(tiny(Generator(hangs)), seed=0, time_limit=0.5)
        inner_stops.append(inner.failures)
        solve(tiny(Generator(hangs)), seed=0, time_limit=30)      # longer than the outer one
        return True

    t = time.perf_counter()
    sol = solve(tiny(Generator(spot_draws), ok), seed=0, time_limit=1.5)
    assert time.perf_counter() - t < 1.5 + 1.0
    assert inner_stops == [{"spot": {"timeout": 1}}]      # the inner limit held inside
    assert sol.failures["ok"] == {"timeout": 1} and not sol.solved
    assert signal.getsignal(signal.SIGALRM) is signal.SIG_DFL
    assert signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


def test_in_another_thread_the_budget_is_checked_between_calls():
    def ok(b, p):
        time.sleep(0.3)
        return False

    out = []
    t = time.perf_counter()
    th = threading.Thread(target=lambda: out.append(solve(tiny(Generator(spot_draws), ok), seed=0,
                                                          time_limit=1.5)))
    th.start()
    th.join(10)
    took = time.perf_counter() - t
    assert out and not out[0].solved and out[0].stop_reason == "time"
    assert took < 1.5 + 1.0, took              # overran by at most one 0.3 s call
    assert out[0].failures["ok"].get("false", 0) >= 1
    assert not any("interrupted" in f.detail for f in out[0].result.failure_records)


def test_a_guarded_call_costs_little_and_an_idle_budget_never_fires():
    b = Budget(30.0)
    with b:
        t = time.perf_counter()
        for _ in range(20000):
            b.call(abs, -1)
        per_call = (time.perf_counter() - t) / 20000
    assert per_call < 5e-6, per_call
    assert not b.expired and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)


# -- item 7: the engine API ----------------------------------------------------------------
def pair_problem(pair):
    return make_problem(PAIR_DOMAIN, PAIR_STREAMS, [("Block", "a")], ("Placed", "a"),
                        {"spot": Function(lambda b: None), "ok": lambda b, p: True, "pair": pair})


def test_three_values_for_two_outputs_is_an_arity_failure_naming_the_stream():
    sol = solve(pair_problem(Function(lambda b: (1, 2, 3))), seed=0, time_limit=3)
    assert not sol.solved and set(sol.failures["pair"]) == {"arity"}
    rec = [f for f in sol.result.failure_records if f.step == "pair"]
    assert rec[0].detail == "stream 'pair' returned 3 values for its 2 outputs (?p ?q)"
    sol = solve(pair_problem(Generator(lambda b: iter([np.zeros(2)] * 5))), seed=0, time_limit=3)
    assert sol.failures["pair"] == {"arity": 5, "exhausted": 1}
    assert any(f.detail == "stream 'pair' returned one ndarray for its 2 outputs (?p ?q)"
               for f in sol.result.failure_records)
    ok = solve(pair_problem(Function(lambda b: [1, 2])), seed=0, time_limit=3)
    assert ok.solved and ok.plan[0].args == ("a", 1, 2)


def test_a_tuple_of_three_for_one_output_is_not_taken_as_the_value():
    seen = []

    def ok(b, p):
        seen.append(p)
        return True

    for spot in (Function(lambda b: (1, 2, 3)), Generator(lambda b: iter([(1, 2, 3)] * 3)),
                 ListFn(lambda b: [(1, 2, 3)])):
        sol = solve(tiny(spot, ok), seed=0, time_limit=3)
        assert not sol.solved and sol.failures["spot"]["arity"] >= 1, sol.failures
        assert set(sol.failures["spot"]) <= {"arity", "exhausted"}
        assert "ok" not in sol.failures and seen == []
        assert any("returned 3 values for its 1 output (?p): a tuple is read as the tuple of "
                   "outputs, so return (value,)" in f.detail for f in sol.result.failure_records)
    # Bare values that are not tuples still stand for the one output.
    for value in (np.array([1.0, 2.0, 3.0]), [1, 2, 3], {"x": 1}, 7):
        sol = solve(tiny(Function(lambda b, v=value: v), ok), seed=0, time_limit=3)
        assert sol.solved and sol.plan[0].args[1] is value
    wrapped = solve(tiny(Function(lambda b: ((1, 2, 3),)), ok), seed=0, time_limit=3)
    assert wrapped.plan[0].args[1] == (1, 2, 3)          # a tuple-valued output, wrapped


def test_stream_map_none_is_an_empty_map():
    with pytest.raises(InputError, match="no entry for 'spot', 'ok'"):
        make_problem(DOMAIN, STREAMS, [("Block", "a")], ("Placed", "a"), None)
    plain = DOMAIN.replace("(Ok ?b ?p))", "(Ok ?b ?p) (Spot ?b ?p))")
    prob = make_problem(plain, None, [("Block", "a"), ("Spot", "a", 1), ("Ok", "a", 1)],
                        ("Placed", "a"), None)
    assert solve(prob, seed=0, time_limit=5).solved
    with pytest.raises(InputError, match="must be a dict from stream names to callables, got str"):
        make_problem(DOMAIN, STREAMS, [("Block", "a")], ("Placed", "a"), "debug")
    for mode in ("debug", "shared_debug"):      # PDDLStream's debug modes: refused by name
        with pytest.raises(ps.NotSupported, match="debug modes"):
            ps.solve(ps.PDDLProblem(DOMAIN, {}, STREAMS, mode, [], ("Placed", "a")))


def test_names_the_stream_file_lacks_are_an_error_naming_them():
    with pytest.raises(InputError, match=r"names 'Spto', 'extra', which the stream file does "
                                         r"not define \(its names: ok, spot\)"):
        tiny(Generator(spot_draws), Spto=lambda b: None, extra=lambda: 0)
    costed = STREAMS.replace(":certified (Spot ?b ?p)", ":certified (and (Spot ?b ?p) (Pos ?p))").replace(
        ":certified (Ok ?b ?p)))", ":certified (Ok ?b ?p))\n  (:function (Far ?p) (Pos ?p)))")
    dom = DOMAIN.replace("(:predicates", "(:functions (Far ?p))\n  (:predicates").replace(
        ":effect (Placed ?b)", ":effect (and (Placed ?b) (increase (total-cost) (Far ?p)))")
    prob = make_problem(dom, costed, [("Block", "a")], ("Placed", "a"),
                        {"spot": Generator(spot_draws), "ok": lambda b, p: True, "FAR": lambda p: 2.5})
    sol = solve(prob, seed=0, time_limit=5)
    assert sol.solved and sol.cost == 2.5


def _draw_problem(rng_kind: bool):
    if rng_kind:
        def spot(b, rng):
            while True:
                yield (round(float(rng.uniform()), 6),)
        spot_kind = Generator(spot, rng=True)
    else:
        def spot(b):
            while True:
                yield (round(float(np.random.uniform()), 6),)
        spot_kind = Generator(spot)
    return tiny(spot_kind, ok=lambda b, p: p > 0.8)


def _plans(rng_kind: bool, seeds, threads: int):
    out = {}

    def one(s):
        sol = solve(_draw_problem(rng_kind), seed=s, time_limit=10)
        out[s] = tuple(sol.plan[0].args) if sol.solved else None

    if threads == 1:
        for s in seeds:
            one(s)
        return out
    pool = [threading.Thread(target=lambda part=seeds[i::threads]: [one(s) for s in part])
            for i in range(threads)]
    for th in pool:
        th.start()
    for th in pool:
        th.join(60)
    return out


def test_threads_rng_streams_match_sequential_and_global_draws_warn():
    seeds = list(range(8))
    before = np.random.get_state()[1].copy()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sequential = _plans(True, seeds, 1)
        assert not caught
        assert _plans(True, seeds, 4) == sequential and not caught     # rng=True: thread-safe
        assert _plans(False, seeds, 1) == _plans(False, seeds, 1)      # alone: seeded, same plans
        assert not caught
        _plans(False, seeds, 4)                                        # shared: warned
    assert (np.random.get_state()[1] == before).all()                  # put back after each solve
    found = [w for w in caught if issubclass(w.category, GlobalRandomWarning)]
    assert 1 <= len(found) <= len(seeds)
    assert "moved during a call of stream 'spot'" in str(found[0].message)
    assert "rng=True" in str(found[0].message)


def test_a_solve_beside_another_does_not_seed_the_global_generators():
    started, release = threading.Event(), threading.Event()

    def waits(b, p):
        started.set()
        release.wait(10)
        return True

    drawn = []

    def spot(b):
        while True:
            drawn.append(float(np.random.uniform()))
            yield (drawn[-1],)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        th = threading.Thread(target=lambda: solve(tiny(Generator(spot_draws), waits), seed=1,
                                                   time_limit=10))
        th.start()
        try:
            assert started.wait(10)
            np.random.seed(5)
            solve(tiny(Generator(spot), ok=lambda b, p: p > 0.8), seed=9, time_limit=5)
        finally:
            release.set()
            th.join(10)
    assert drawn[0] == np.random.RandomState(5).uniform() != np.random.RandomState(9).uniform()
    # Both solves saw the globals move: the main one's own stream, the thread's during its wait.
    streams = sorted(str(w.message).split("call of stream ")[1].split(" ")[0] for w in caught
                     if issubclass(w.category, GlobalRandomWarning))
    assert streams == ["'ok'", "'spot'"]
