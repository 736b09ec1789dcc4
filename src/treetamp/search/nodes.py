"""The tree's data: branch depths (segments), branches and nodes.

Tree shape: extended root -> one `skeleton` node per opened skeleton -> its first depth ->
... A `decision` or `transition` node stands *before* its depth: it holds what the steps
so far produced (bindings, world state token, motion cost) and its children are the
results of running its depth. A `terminal` node ends an iteration: success after the
last depth, or the failure of a step.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, Iterable, Literal

from treetamp.search.interfaces import Decision, Failure
from treetamp.skeleton.types import ActionStep, Skeleton, Step

NodeKind = Literal["root", "skeleton", "decision", "transition", "terminal"]
SegmentKind = Literal["decision", "transition"]


@dataclass(frozen=True)
class Segment:
    """One depth of a branch: a single step with a free choice, or a run of steps without one."""

    kind: SegmentKind
    steps: tuple[Step, ...]
    decision: Decision | None = None

    @property
    def text(self) -> str:
        return " ; ".join(str(s) for s in self.steps)


def segment_operators(operators: Iterable[Step],
                      decision_of: Callable[[Step], Decision | None]) -> tuple[Segment, ...]:
    """Split an operator plan into depths: each decision step alone, the runs between merged."""
    segments: list[Segment] = []
    run: list[Step] = []
    for step in operators:
        decision = decision_of(step)
        if decision is None:
            run.append(step)
            continue
        if run:
            segments.append(Segment("transition", tuple(run)))
            run = []
        segments.append(Segment("decision", (step,), decision))
    if run:
        segments.append(Segment("transition", tuple(run)))
    return tuple(segments)


@dataclass(frozen=True)
class Branch:
    """One skeleton as the search sees it; `index` is the order in which the root opened it."""

    skeleton: Skeleton
    segments: tuple[Segment, ...]
    index: int

    @property
    def depth_total(self) -> int:
        """The paper's depth_i: how many depths a complete binding passes through."""
        return len(self.segments)

    @cached_property
    def horizons(self) -> tuple[int, ...]:
        """Per depth: the next depth whose decision is made by the same stream (the next
        object's grasp direction after this one's), else one past the last depth. A failure
        before it is this depth's to answer with another choice (search/tree.py)."""
        out = [self.depth_total + 1] * len(self.segments)
        seen: dict[str, int] = {}
        for level in range(len(self.segments) - 1, -1, -1):
            seg = self.segments[level]
            if seg.kind == "decision":
                name = seg.steps[0].name
                out[level] = seen.get(name, self.depth_total + 1)
                seen[name] = level
        return tuple(out)

    @cached_property
    def _after(self) -> tuple[tuple[Step, ...], ...]:
        # per depth, the steps of every later depth (built back to front, once per branch)
        out = [()] * len(self.segments)
        for level in range(len(self.segments) - 2, -1, -1):
            out[level] = self.segments[level + 1].steps + out[level + 1]
        return tuple(out)

    def steps_after(self, level: int) -> tuple[Step, ...]:
        """The steps of every depth after `level`, in order (a policy's look ahead), built
        once per branch: the search asks before every decision."""
        return self._after[level]


def skeleton_text(skeleton: Skeleton) -> str:
    actions = [str(op) for op in skeleton.operators if isinstance(op, ActionStep)]
    return " ".join(actions or [str(a) for a in skeleton.actions])


@dataclass(eq=False)
class Node:
    """A tree node. Identity, not value, makes two nodes equal (they sit in lists of children)."""

    id: int
    kind: NodeKind
    parent: Node | None = field(default=None, repr=False)
    depth: int = 0                      # distance from the extended root
    level: int = 0                      # branch depths completed on the way here (eq. 2's depth_end)
    branch: Branch | None = field(default=None, repr=False)
    bindings: dict[str, Any] = field(default_factory=dict, repr=False)
    state: Any = field(default=None, repr=False)
    motion_cost: float = 0.0            # base + arm motion from the branch start to here
    decision: Any = field(default=None, repr=False)  # the choice on the edge from the parent
    step: str | None = None             # text of the step(s) this node runs, or that failed here
    visits: int = 0
    value: float = 0.0
    alive: bool = True                  # False: nothing new can come from this subtree
    children: list[Node] = field(default_factory=list, repr=False)
    success: bool = False
    failure: Failure | None = None
    reward: float | None = None         # terminals only
    exhausted: bool = False             # no new child could differ: policy declined / deterministic
    deferred: bool = False              # discrete: the policy pruned the rest until all children die
    last_end: int | None = None         # branch depth where the last descent through here ended
    pressure: int = 0                   # later failures that named what this sample put in place
    on_plan: bool = False               # on the path of the returned plan
    choices: tuple[Any, ...] | None = field(default=None, repr=False)  # a dynamic decision's, once asked

    @property
    def is_terminal(self) -> bool:
        return self.kind == "terminal"

    @property
    def segment(self) -> Segment | None:
        """The depth this node runs (decision and transition nodes only)."""
        if self.kind not in ("decision", "transition") or self.branch is None:
            return None
        return self.branch.segments[self.level]

    def decision_choices(self) -> tuple[Any, ...] | None:
        """This node's discrete choices; None for a dynamic decision not asked yet."""
        seg = self.segment
        if seg is None or seg.decision is None:
            return None
        if seg.decision.dynamic:
            return self.choices
        return seg.decision.choices

    def alive_children(self) -> list[Node]:
        return [c for c in self.children if c.alive]

    def tried(self) -> list[Any]:
        """Decisions already taken from this node, in the order they were taken."""
        return [c.decision for c in self.children]

    def path_from_root(self) -> list[Node]:
        path: list[Node] = []
        node: Node | None = self
        while node is not None:
            path.append(node)
            node = node.parent
        path.reverse()
        return path

    def walk(self) -> Iterable[Node]:
        """Every node of this subtree, parents before children, children in creation order."""
        stack = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.children))
