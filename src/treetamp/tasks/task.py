"""A task is data: what a user writes to run their own problem on the robot.

A task extends the robot's base task (drive, pick, place; tasks/robot.py) with its own
PDDL, streams and Python. Everything is optional; the built-in pick/place task is the
empty extension:

    Task(name="kitchen",
         domain=HERE / "kitchen_domain.pddl",      # predicates, actions, axioms it adds
         facts=kitchen_facts,                       # scene -> extra init facts (PDDL text)
         replay={"clean": symbolic, "cook": symbolic})

- `domain`: a PDDL domain that may use the robot's predicates; its actions are added (one
  with a robot action's name replaces it). Text or a path.
- `streams`, `stream_map`: a stream file over the merged domain, and `stream_map(robot)`
  returning its callables (engine kinds: Sampler, Function, ...). `robot` is a
  tasks.robot.Robot: the planning World, its streams, the scene.
- `facts(spec)`: PDDL atoms to add to the scene's problem (`"(Sink sink1)"`).
- `actions(robot)`: action name -> callable applying it to the World (as a robot action
  does), for actions with a physical effect later streams must see.
- `replay`: action name -> callable(*plan args) -> the motions the validator replays
  (`symbolic` for an action that moves nothing). Every action the task adds needs one:
  a plan the validator could not replay is never called validated.
"""
from __future__ import annotations

import importlib.util
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from treetamp.errors import InputError


def symbolic(*args: Any) -> list:
    """The replay of an action that moves nothing: its effects are facts, checked symbolically."""
    return []


@dataclass(frozen=True, eq=False)      # one task is one object: hashed by identity
class Task:
    name: str
    description: str = ""
    domain: str | Path | None = None
    streams: str | Path | None = None
    stream_map: Callable[[Any], Mapping[str, Any]] | None = None
    facts: Callable[[Any], Iterable[str]] | None = None
    actions: Callable[[Any], Mapping[str, Callable]] | None = None
    replay: Mapping[str, Callable[..., list]] = field(default_factory=dict)
    source: str = "<built-in>"


_REGISTRY: dict[str, Task] = {}
_BUILTINS = ("treetamp.tasks.robot", "treetamp.tasks.kitchen")
DEFAULT = "pick"


def register(task: Task) -> Task:
    """Make a task known by name (`treetamp solve --task NAME`, a scene's `task: NAME`)."""
    if not isinstance(task, Task):
        raise TypeError(f"register() takes a Task, got {type(task).__name__}")
    _REGISTRY[task.name] = task
    return task


def _load_builtins() -> None:
    for mod in _BUILTINS:
        if mod not in sys.modules:
            importlib.import_module(mod)


def registered() -> dict[str, Task]:
    """Every registered task by name, the built-in ones included."""
    _load_builtins()
    return dict(sorted(_REGISTRY.items()))


def get_task(ref: str | Path | Task | None, base_dir: str | Path | None = None) -> Task:
    """A task by registered name, or from a path: a .py module or a folder holding task.py
    that defines `task = Task(...)`. A relative path is taken from `base_dir` (a scene's
    folder) when it exists there. None or "" is the pick/place task."""
    if isinstance(ref, Task):
        return ref
    ref = str(ref or DEFAULT)
    _load_builtins()
    if ref in _REGISTRY:
        return _REGISTRY[ref]
    path = Path(ref)
    if base_dir is not None and not path.is_absolute() and (Path(base_dir) / path).exists():
        path = Path(base_dir) / path
    if path.is_dir():
        path = path / "task.py"
    if not path.is_file():
        raise InputError(f"unknown task {ref!r}: expected a registered task "
                         f"({', '.join(sorted(_REGISTRY))}), a .py file or a folder with task.py", ref)
    return _load_module_task(path)


def _load_module_task(path: Path) -> Task:
    name = "treetamp_user_task_" + "".join(c if c.isalnum() else "_" for c in str(path.resolve()))
    if name in sys.modules:
        mod = sys.modules[name]
    else:
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise InputError("cannot import this file as a Python module", str(path))
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        try:
            spec.loader.exec_module(mod)
        except InputError:
            del sys.modules[name]
            raise
        except Exception as exc:  # noqa: BLE001 - the user's module: say where, not a traceback
            del sys.modules[name]
            line = _error_line(exc, path)
            raise InputError(f"importing the task failed: {type(exc).__name__}: {exc}", str(path), line) from None
    task = getattr(mod, "task", None)
    if not isinstance(task, Task):
        raise InputError("a task module must define `task = treetamp.tasks.Task(...)`", str(path))
    return task if task.source != "<built-in>" else _with_source(task, str(path))


def _with_source(task: Task, source: str) -> Task:
    from dataclasses import replace

    return replace(task, source=source)


def _error_line(exc: BaseException, path: Path) -> int | None:
    if isinstance(exc, SyntaxError):
        return exc.lineno
    tb = exc.__traceback__
    line = None
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename) == path:
            line = tb.tb_lineno
        tb = tb.tb_next
    return line
