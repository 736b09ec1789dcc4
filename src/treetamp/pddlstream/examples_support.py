"""The helpers PDDLStream's examples import from pddlstream.utils (files, timing, strings,
a profiler that profiles nothing, their argument parser)."""
from __future__ import annotations

import argparse
import os
import random
import shutil
import time

__all__ = ["read", "get_file_path", "read_pddl", "read_pddl_pair", "ensure_dir", "safe_rm_dir",
           "elapsed_time", "safe_zip", "flatten", "find_unique", "implies", "randomize",
           "inf_generator", "inclusive_range", "str_eq", "str_from_object",
           "sorted_str_from_list", "user_input", "Profiler", "create_parser"]


# -- the helpers PDDLStream's examples import from pddlstream.utils -------------------------
def read(filename) -> str:
    with open(filename) as f:
        return f.read()


def get_file_path(file, rel_path) -> str:
    return os.path.join(os.path.dirname(os.path.abspath(file)), rel_path)


def read_pddl(this_file, pddl_filename) -> str:
    return read(get_file_path(this_file, pddl_filename))


def read_pddl_pair(file, **kwargs) -> tuple[str, str]:
    return read_pddl(file, "domain.pddl"), read_pddl(file, "problem.pddl")


def ensure_dir(f) -> None:
    d = os.path.dirname(f)
    if d and not os.path.exists(d):
        os.makedirs(d)


def safe_rm_dir(d) -> None:
    if os.path.exists(d):
        shutil.rmtree(d)


def elapsed_time(start_time) -> float:
    return time.time() - start_time


def safe_zip(sequence1, sequence2):
    if len(sequence1) != len(sequence2):
        raise ValueError(f"lengths differ: {len(sequence1)} and {len(sequence2)}")
    return zip(sequence1, sequence2)


def flatten(iterable_of_iterables):
    return (item for iterable in iterable_of_iterables for item in iterable)


def find_unique(test, sequence):
    found = [item for item in sequence if test(item)]
    if len(found) != 1:
        raise RuntimeError(f"{len(found)} elements satisfy the test, expected one")
    return found[0]


def implies(a, b) -> bool:
    return not a or b


def randomize(iterable) -> list:
    sequence = list(iterable)
    random.shuffle(sequence)
    return sequence


def inf_generator():
    i = 0
    while True:
        yield i
        i += 1


def inclusive_range(start, stop, step=1) -> list:
    out, x = [], start
    while x < stop:
        out.append(x)
        x += step
    return out + [stop] if out and out[-1] != stop and abs(out[-1] + step - stop) < 1e-9 else out


def str_eq(s1, s2, ignore_case=True) -> bool:
    return s1.lower() == s2.lower() if ignore_case else s1 == s2


def str_from_object(obj, ndigits=None) -> str:
    if type(obj) is list:
        return "[" + ", ".join(str_from_object(x, ndigits) for x in obj) + "]"
    if type(obj) is tuple:
        return "(" + ", ".join(str_from_object(x, ndigits) for x in obj) + ")"
    if isinstance(obj, dict):
        items = sorted((str_from_object(k, ndigits), str_from_object(v, ndigits)) for k, v in obj.items())
        return "{" + ", ".join(f"{k}: {v}" for k, v in items) + "}"
    if isinstance(obj, (set, frozenset)):
        return "{" + ", ".join(sorted(str_from_object(x, ndigits) for x in obj)) + "}"
    if ndigits is not None and isinstance(obj, float):
        return f"{round(obj, ndigits) + 0.0:.{ndigits}f}"
    return str(obj)


def sorted_str_from_list(obj, **kwargs) -> str:
    return "[" + ", ".join(sorted(str_from_object(x, **kwargs) for x in obj)) + "]"


def user_input(message="") -> str:
    return input(message)


class Profiler:
    """Accepted as a context manager; profiles nothing (cProfile would slow the solve)."""

    def __init__(self, field=None, num=10) -> None:
        self.field, self.num = field, num

    def __enter__(self) -> "Profiler":
        return self

    def __exit__(self, *exc) -> bool:
        return False


def create_parser(default_algorithm="adaptive") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    parser.add_argument("-a", "--algorithm", type=str, default=default_algorithm,
                        help="accepted for PDDLStream's examples; treetamp has one algorithm")
    parser.add_argument("-u", "--unit", action="store_true", help="accepted; no effect")
    return parser
