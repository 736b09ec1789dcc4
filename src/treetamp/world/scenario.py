"""Scenario files (DESIGN §8): parse, validate with file:line:column messages, write back.

Parsing walks PyYAML's node tree (yaml.compose) instead of plain dicts so that every
error can point at the offending key or value. Geometry checks live in checks.py and
name a field path such as ("boxes", 1, "pose"); this module turns that path into the
node's line and column.

Format decisions beyond DESIGN §8 (also written in docs/ARCHITECTURE.md by the lead):
- `pose` is [x, y, yaw] as in DESIGN; [x, y, z, yaw] is also accepted, z being the
  height of the bottom face, and must match the support's top (else "floats"/"sunk").
- `on` names `floor`, a table, an obstacle (a static shelf or block), or, for a box,
  another box (a stack: x, y, yaw in world coordinates, the height from the box below).
- `family` and `obstacles` are optional; every other key is required; unknown keys
  are errors (they are usually typos).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from treetamp.errors import InputError

NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")
# Plain scalars such as 1e-9 or 5E3: YAML 1.1 (PyYAML) wants a dot in a float, so it
# reads them as strings; every other number form is resolved by PyYAML itself. Only plain
# scalars (style None, or '' from libyaml): a quoted '1e-9' is meant as a string.
_EXP_NUMBER = re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$")
GOAL_RE = re.compile(r"^\(\s*holding\s+([A-Za-z][A-Za-z0-9_\-]*)\s*\)$", re.IGNORECASE)


@dataclass(frozen=True)
class Table:
    name: str
    center: tuple[float, float]
    size: tuple[float, float, float]      # sx, sy, height

    @property
    def height(self) -> float:
        return self.size[2]


@dataclass(frozen=True)
class Obstacle:
    name: str
    on: str
    pose: tuple[float, float, float]      # x, y, yaw (world)
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Box:
    name: str
    on: str
    pose: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class Region:
    """An axis-aligned rectangle on a table top (world coordinates): a place to put boxes,
    drawn in pictures, never a collision body."""

    name: str
    on: str
    center: tuple[float, float]
    size: tuple[float, float]
    kind: str = ""          # what the task makes of it: "sink", "stove", ... ("" plain)


@dataclass(frozen=True)
class SceneSpec:
    name: str
    family: str
    robot_base: tuple[float, float, float]
    tables: tuple[Table, ...]
    obstacles: tuple[Obstacle, ...]
    boxes: tuple[Box, ...]
    goal: str
    source: str = "<memory>"
    regions: tuple[Region, ...] = ()
    task: str = ""                       # a registered task's name or a path ("": pick/place)
    # Where the goal text starts in its file (line, column, quoted), for goal messages.
    goal_at: tuple[int, int, bool] | None = field(default=None, compare=False)

    def goal_error(self, offset: int, message: str):
        """An InputError at a character offset of the goal text."""
        if self.goal_at is None:
            return InputError(f"goal: {message}", self.source)
        line, col, quoted = self.goal_at
        return InputError(message, self.source, line, col + offset + (1 if quoted else 0))

    @property
    def target(self) -> str:
        """The box the goal is about: the held one of `(Holding NAME)`, else the first
        box an `(On ...)` fact names ("" when the goal does not parse)."""
        m = GOAL_RE.match(self.goal.strip())
        if m:
            return m.group(1)
        from treetamp.world.goals import parse_goal

        try:
            facts = parse_goal(self.goal)
        except ValueError:
            return ""
        held = [f[1] for f in facts if f[0] == "holding"]
        return held[0] if held else facts[0][1]

    def box(self, name: str) -> Box:
        for b in self.boxes:
            if b.name == name:
                return b
        raise KeyError(name)

    def support_top(self, name: str) -> float:
        """Height of the top face of a support (floor, table or obstacle)."""
        if name == "floor":
            return 0.0
        for t in self.tables:
            if t.name == name:
                return t.size[2]
        for o in self.obstacles + self.boxes:        # a shelf on a post, a box on a box
            if o.name == name:
                return self.support_top(o.on) + o.size[2]
        raise KeyError(name)

    def bottom(self, item: Obstacle | Box) -> float:
        return self.support_top(item.on)


# ---------------------------------------------------------------- reading nodes

# libyaml's composer gives the same node tree with the same marks in a tenth of the time
# (0.3 ms against 3.5 ms for a cluttered scene): part of every solve's load.
_COMPOSER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

class _Reader:
    def __init__(self, file: str) -> None:
        self.file = file
        self._loader = yaml.SafeLoader("")

    def error(self, node: yaml.Node | None, message: str) -> InputError:
        if node is None:
            return InputError(message, self.file)
        m = node.start_mark
        return InputError(message, self.file, m.line + 1, m.column + 1)

    def mapping(self, node: yaml.Node, what: str, required: tuple[str, ...],
                optional: tuple[str, ...] = ()) -> dict[str, yaml.Node]:
        if not isinstance(node, yaml.MappingNode):
            raise self.error(node, f"{what} must be a mapping with keys {', '.join(required + optional)}")
        out: dict[str, yaml.Node] = {}
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else None
            if key not in required + optional:
                raise self.error(k, f"unknown field {key!r} in {what} (expected {', '.join(required + optional)})")
            if key in out:
                raise self.error(k, f"duplicate field {key!r} in {what}")
            out[key] = v
        for key in required:
            if key not in out:
                raise self.error(node, f"missing field {key!r} in {what}")
        return out

    def string(self, node: yaml.Node, what: str) -> str:
        if not isinstance(node, yaml.ScalarNode) or node.tag != "tag:yaml.org,2002:str":
            raise self.error(node, f"{what} must be a string")
        return node.value

    def name(self, node: yaml.Node, what: str) -> str:
        s = self.string(node, what)
        if not NAME_RE.match(s):
            raise self.error(node, f"{what} {s!r} is not a valid name (letters, digits, '_' or '-', starting with a letter)")
        return s

    def number(self, node: yaml.Node, what: str) -> float:
        if isinstance(node, yaml.ScalarNode) and not node.style and _EXP_NUMBER.match(node.value):
            v = float(node.value)          # 1e-9: a number in YAML 1.2, a string to YAML 1.1
        elif not isinstance(node, yaml.ScalarNode) or node.tag not in (
                "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"):
            raise self.error(node, f"{what} must be a number, got {getattr(node, 'value', node)!r}")
        else:
            v = float(self._loader.construct_object(node))
        if not math.isfinite(v):
            raise self.error(node, f"{what} must be finite")
        return v

    def numbers(self, node: yaml.Node, what: str, lengths: tuple[int, ...]) -> tuple[float, ...]:
        if not isinstance(node, yaml.SequenceNode) or len(node.value) not in lengths:
            n = " or ".join(str(x) for x in lengths)
            raise self.error(node, f"{what} must be a list of {n} numbers")
        return tuple(self.number(v, what) for v in node.value)

    def sequence(self, node: yaml.Node, what: str) -> list[yaml.Node]:
        if isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null":
            return []
        if not isinstance(node, yaml.SequenceNode):
            raise self.error(node, f"{what} must be a list")
        return list(node.value)


def _positive(r: _Reader, node: yaml.Node, size: tuple[float, ...], what: str) -> None:
    if any(v <= 0 for v in size):
        raise r.error(node, f"{what} must be positive, got {list(size)}")


def parse_scene(text: str, file: str = "<input>"
                ) -> tuple[SceneSpec, dict[tuple, yaml.Node], dict[tuple, float]]:
    """Parse YAML text into a SceneSpec; also return the node of every field path and the
    explicit bottom heights given as [x, y, z, yaw] poses, keyed by ("boxes", i)."""
    r = _Reader(file)
    try:
        root = yaml.compose(text, Loader=_COMPOSER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        msg = f"not valid YAML: {getattr(exc, 'problem', None) or exc}"
        if mark is not None:
            raise InputError(msg, file, mark.line + 1, mark.column + 1) from None
        raise InputError(msg, file) from None
    if root is None:
        raise InputError("empty scenario file", file)
    nodes: dict[tuple, yaml.Node] = {(): root}
    top = r.mapping(root, "the scene", ("name", "robot", "tables", "boxes", "goal"),
                    ("family", "obstacles", "regions", "task"))
    for k, v in top.items():
        nodes[(k,)] = v
    name = r.name(top["name"], "name")
    family = r.string(top["family"], "family") if "family" in top else "custom"
    robot = r.mapping(top["robot"], "robot", ("base",))
    nodes[("robot", "base")] = robot["base"]
    base = r.numbers(robot["base"], "robot base [x, y, yaw]", (3,))

    tables = []
    for i, tn in enumerate(r.sequence(top["tables"], "tables")):
        f = r.mapping(tn, f"tables[{i}]", ("name", "center", "size"))
        for k, v in f.items():
            nodes[("tables", i, k)] = v
        nodes[("tables", i)] = tn
        size = r.numbers(f["size"], "table size [sx, sy, height]", (3,))
        _positive(r, f["size"], size, "table size")
        tables.append(Table(r.name(f["name"], "table name"),
                            r.numbers(f["center"], "table center [x, y]", (2,)), size))

    def items(key: str, cls):
        out = []
        seq = r.sequence(top[key], key) if key in top else []
        for i, n in enumerate(seq):
            f = r.mapping(n, f"{key}[{i}]", ("name", "on", "pose", "size"))
            for k, v in f.items():
                nodes[(key, i, k)] = v
            nodes[(key, i)] = n
            pose = r.numbers(f["pose"], "pose [x, y, yaw] or [x, y, z, yaw]", (3, 4))
            size = r.numbers(f["size"], "size [sx, sy, sz]", (3,))
            _positive(r, f["size"], size, "size")
            if len(pose) == 4:
                nodes[(key, i, "z")] = f["pose"].value[2]
            out.append((cls(r.name(f["name"], f"{key[:-1]} name"), r.name(f["on"], "support"),
                            (pose[0], pose[1], pose[-1]), size), pose[2] if len(pose) == 4 else None))
        return out

    obstacles = items("obstacles", Obstacle)
    boxes = items("boxes", Box)
    regions = []
    for i, rn in enumerate(r.sequence(top["regions"], "regions") if "regions" in top else []):
        f = r.mapping(rn, f"regions[{i}]", ("name", "on", "center", "size"), ("kind",))
        for k, v in f.items():
            nodes[("regions", i, k)] = v
        nodes[("regions", i)] = rn
        size = r.numbers(f["size"], "region size [sx, sy]", (2,))
        _positive(r, f["size"], size, "region size")
        regions.append(Region(r.name(f["name"], "region name"), r.name(f["on"], "table"),
                              r.numbers(f["center"], "region center [x, y]", (2,)), size,
                              r.name(f["kind"], "region kind") if "kind" in f else ""))
    goal = r.string(top["goal"], "goal")
    task = r.string(top["task"], "task") if "task" in top else ""
    gm = top["goal"].start_mark
    spec = SceneSpec(name, family, base, tuple(tables), tuple(o for o, _ in obstacles),
                     tuple(b for b, _ in boxes), goal, file, tuple(regions), task,
                     (gm.line + 1, gm.column + 1, top["goal"].style in ("'", '"')))
    # Explicit heights are checked with the geometry, keyed by field path.
    heights = {("obstacles", i): z for i, (_, z) in enumerate(obstacles) if z is not None}
    heights.update({("boxes", i): z for i, (_, z) in enumerate(boxes) if z is not None})
    return spec, nodes, heights


def load_scenario_text(text: str, file: str = "<input>") -> SceneSpec:
    from treetamp.world.checks import scene_problems

    spec, nodes, heights = parse_scene(text, file)
    problems = scene_problems(spec, heights)
    if problems:
        path, message = problems[0]
        more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
        if path[:1] == ("goal",) and len(path) == 2:
            raise spec.goal_error(path[1], message + more)
        node = None
        for k in range(len(path), -1, -1):        # the deepest node we know for this path
            node = nodes.get(tuple(path[:k]))
            if node is not None:
                break
        more = f" (and {len(problems) - 1} more problem(s))" if len(problems) > 1 else ""
        raise _Reader(file).error(node, message + more)
    return spec


def _builtin_dir():
    # The package is installed as files (pip, editable or not): a plain path, without
    # importlib.resources' readers (zipfile and more, ~3 ms of imports per process).
    return Path(__file__).resolve().parent.parent / "data" / "scenes"


def builtin_names() -> list[str]:
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".yaml"))


def load_scenario(path_or_builtin_name: str) -> SceneSpec:
    """Load a scenario file, or a built-in scene by name; InputError on any bad input."""
    arg = str(path_or_builtin_name)
    path = Path(arg)
    if path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read scenario: {exc}", arg) from None
        return load_scenario_text(text, arg)
    if arg in builtin_names():
        res = _builtin_dir() / f"{arg}.yaml"
        return load_scenario_text(res.read_text(encoding="utf-8"), str(res))
    if path.exists():
        raise InputError("not a file", arg)
    raise InputError(f"no such scenario file or built-in scene (built-ins: {', '.join(builtin_names())})", arg)


# ---------------------------------------------------------------- writing

def _num(v: float) -> str:
    v = round(float(v), 4)
    if v == 0:
        v = 0.0                       # never write -0.0
    return repr(v)


def _vec(vals) -> str:
    return "[" + ", ".join(_num(v) for v in vals) + "]"


def scene_to_yaml(spec: SceneSpec) -> str:
    """The scene in the DESIGN §8 layout; identical text for identical specs on any machine."""
    lines = [f"name: {spec.name}", f"family: {spec.family}",
             f"robot: {{base: {_vec(spec.robot_base)}}}"]
    lines.append("tables:" if spec.tables else "tables: []")
    for t in spec.tables:
        lines.append(f"  - {{name: {t.name}, center: {_vec(t.center)}, size: {_vec(t.size)}}}")
    for key, seq in (("obstacles", spec.obstacles), ("boxes", spec.boxes)):
        lines.append(f"{key}:" if seq else f"{key}: []")
        for o in seq:
            lines.append(f"  - {{name: {o.name}, on: {o.on}, pose: {_vec(o.pose)}, size: {_vec(o.size)}}}")
    if spec.task:
        lines.insert(2, f"task: {spec.task}")
    if spec.regions:
        lines.append("regions:")
        for g in spec.regions:
            kind = f", kind: {g.kind}" if g.kind else ""
            lines.append(f"  - {{name: {g.name}, on: {g.on}, center: {_vec(g.center)}, "
                         f"size: {_vec(g.size)}{kind}}}")
    lines.append(f"goal: '{spec.goal}'" if ":" in spec.goal else f"goal: {spec.goal}")
    return "\n".join(lines) + "\n"
