"""EXTENDED-TREE-SEARCH (paper alg. 4): the loop, the extended root, termination, the result."""
from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Iterable, Iterator, Literal

import numpy as np

from treetamp.search.blame import Blame
from treetamp.search.blameplan import refutations_in
from treetamp.search.config import SearchConfig
from treetamp.search.expand import Expander
from treetamp.search.failures import FailureLog
from treetamp.search.interfaces import Failure, Policy, StepRunner
from treetamp.search.nodes import Node
from treetamp.search.plan import PlanStep, best_success, extract_plan, mark_plan_path
from treetamp.search.tree import backup, child_select, expand_test, refresh
from treetamp.search.ucb import select_ucb
from treetamp.skeleton.types import Skeleton

# How many unopened skeletons the failure-guided rule looks at.
LOOKAHEAD = 64

StopReason = Literal["solved", "time", "exhausted", "max-iterations"]


@dataclass(frozen=True)
class SearchResult:
    """What a search found, and what it cost.

    `plan` holds (action, argument values): placeholders resolved through `bindings`, real
    objects as their names. `stop_reason`: "solved" (first plan, when the config stops
    there), "time" (budget spent, searching or by a skeleton source whose planner ran out of
    it: `budget_ended`), "exhausted" (every branch dead and no skeleton left: no
    plan exists within the caps), "max-iterations".
    """

    solved: bool
    plan: list[PlanStep]
    bindings: dict[str, Any]
    skeleton: Skeleton | None
    iterations: int
    nodes: int
    skeletons_opened: int
    failures: Counter[tuple[str, str]]
    failure_records: list[Failure]
    time_s: float
    stop_reason: StopReason
    value: float                        # reward of the returned plan, else the root's value
    policy: str
    root: Node = field(repr=False)
    # What failures blamed (search/blame.py): objects, confirmed obstructions, refuted tests.
    blame: Blame = field(default_factory=Blame, repr=False)


def _wants_new_branch(root: Node, visits: int, k: float) -> bool:
    """Open the next skeleton when there is none, none is alive, or visits > k * n**2."""
    n = len(root.children)
    return n == 0 or not any(c.alive for c in root.children) or visits > k * n * n


def _descend(node: Node, ex: Expander, config: SearchConfig, path: list[Node]) -> Node | None:
    """One descent below the root: visit, expand or select, until a terminal (returned).

    None when the descent got stuck at a node that can neither expand nor select (a policy
    that declined, a decision without choices); the backup then marks that node dead.
    """
    while True:
        node.visits += 1
        path.append(node)
        if node.is_terminal:
            return node
        if node.kind == "skeleton" and node.branch is not None and node.branch.depth_total == 0:
            # The empty skeleton (the goal holds at the start): open_branch already made its
            # success terminal, which no expansion or selection would ever reach.
            node = node.children[0]
            continue
        nxt: Node | None = None
        if expand_test(node, config):
            nxt = ex.new_child(node)
        if nxt is None:
            nxt = child_select(node, config)
        if nxt is None:
            return None
        node = nxt


def _widen_caps(root: Node, config: SearchConfig, rounds: int) -> SearchConfig | None:
    """Every branch is dead. If a continuous decision was closed only by its cap, double the
    cap and revive what that reopens, so the search stays complete in the limit while an
    impossible problem still ends (after `cap_doublings` rounds). None: nothing to reopen."""
    cap = config.max_continuous_children
    if cap is None or rounds >= config.cap_doublings:
        return None
    capped = any(n.kind == "decision" and n.segment is not None and n.segment.decision is not None
                 and n.segment.decision.kind == "continuous" and not n.exhausted
                 and len(n.children) >= cap for n in root.walk())
    if not capped:
        return None
    wider = replace(config, max_continuous_children=cap * 2)
    for node in reversed(list(root.walk())):       # children before their parents
        if node.kind != "root":
            refresh(node, wider)
    root.alive = any(c.alive for c in root.children)
    return wider if root.alive else None


class _Skeletons:
    """The lazy skeleton source: pulled one at a time, cheapest first as the caller orders them.

    Failure-guided opening (config.failure_guided): a step that failed on a real object its
    branch never acts on (a test `CFree a #p b p-b` failing where box b stands, in a skeleton
    that never moves b) *blames* that object. The next skeleton opened is then the first
    one, in the caller's order, whose actions take the most-blamed objects as arguments, and
    such a skeleton is opened without waiting for the widening count. This only reorders the
    skeletons: every one is still opened in time, so no solution is lost.
    """

    def __init__(self, skeletons: Iterable[Skeleton]) -> None:
        self._it = iter(skeletons)
        self._pending: list[Skeleton] = []
        self.more = True
        # A source may plan skeletons for the blame itself (engine.skeletons.SkeletonSource):
        # `targeted(blame)` returns new ones, which go first.
        self._targeted = getattr(skeletons, "targeted", None)
        # ... and `refute(refutations)`: skeletons planned without the refuted tests.
        self._refute = getattr(skeletons, "refute", None)
        self._refuted: set = set()
        self._noticed: set = set()            # obstructions the source was told about
        self._origin: dict[int, frozenset] = {}   # targeted skeleton -> the obstructions it undoes
        self._forgotten = 0
        self._later: list[Skeleton] = []      # demoted: handed out once the source is dry

    def notice(self, blame: Counter) -> bool:
        """New blame: the source's skeletons for it go first. True when some came."""
        added = False
        refuted = set(getattr(blame, "refuted", ()))
        if refuted - self._refuted:
            self._refuted |= refuted
            # Skeletons that count on a refuted test wait behind the rest (never dropped).
            stale = {id(sk) for sk in self._pending if refutations_in(sk) & refuted}
            self._later += [sk for sk in self._pending if id(sk) in stale]
            self._pending = [sk for sk in self._pending if id(sk) not in stale]
            if self._refute is not None:
                extra = [sk for sk in self._refute(refuted) if not refutations_in(sk) & refuted]
                if extra:
                    self._pending[:0] = extra
                    self.more = added = True
        if self._targeted is not None:
            obstructions = set(getattr(blame, "obstructions", ()))
            new = frozenset(obstructions - self._noticed)
            self._noticed |= obstructions
            extra = list(self._targeted(blame)) if (obstructions or len(blame)) else []
            if extra:
                for sk in extra:
                    self._origin[id(sk)] = new
                self._pending[:0] = extra
                self.more = added = True
        return added

    def later(self, skeleton: Skeleton) -> None:
        """Hand `skeleton` out again once the source is dry."""
        self._later.append(skeleton)
        self.more = True

    def _demote(self, blame: Counter | None) -> None:
        """Targeted skeletons whose obstructions were all forgotten (undoing them did not
        help) lose their place at the front: they wait behind the rest, not dropped."""
        forgotten = getattr(blame, "forgotten", None)
        if not forgotten or len(forgotten) == self._forgotten:
            return
        self._forgotten = len(forgotten)
        stale = {id(sk) for sk in self._pending if self._origin.get(id(sk)) and self._origin[id(sk)] <= forgotten}
        if stale:
            self._later += [sk for sk in self._pending if id(sk) in stale]
            self._pending = [sk for sk in self._pending if id(sk) not in stale]

    def _fill(self, upto: int, plan_more: bool = True) -> None:
        """Pull skeletons until `upto` are pending. A look-ahead (plan_more=False) takes only
        what a lazy source has planned already (its `ready()`), never makes it plan more."""
        ready = getattr(self._it, "ready", None)
        if not plan_more and ready is not None:
            upto = min(upto, len(self._pending) + ready())
        while len(self._pending) < upto:
            sk = next(self._it, None)
            if sk is None:
                break
            if self._refuted and refutations_in(sk) & self._refuted:
                self._later.append(sk)       # it counts on a refuted test: after the rest
                continue
            self._pending.append(sk)

    def next(self, blame: Counter | None = None, lookahead: int = 0) -> Skeleton | None:
        if not self.more:
            return None
        self._demote(blame)
        self._fill(1)
        if blame:
            self._fill(lookahead, plan_more=False)
        if not self._pending and self._later:
            self._pending, self._later = self._later, []
        if not self._pending:
            self.more = False
            return None
        pick = 0
        if blame:
            scores = [_score(sk, blame) for sk in self._pending]
            best = max(scores)
            if best[0] > 0:
                pick = scores.index(best)
        return self._pending.pop(pick)

    def has_blamed(self, blame: Counter, lookahead: int) -> bool:
        self._fill(lookahead, plan_more=False)
        return any(_score(sk, blame)[0] > 0 for sk in self._pending)


def _score(skeleton: Skeleton, blame: Counter) -> tuple[int, int]:
    """How much blame the skeleton's actions address, and how early (moving the blocker
    first, not after the failing step).

    With confirmed obstructions (search/blame.Blame) "how much" is how many of the actions
    they stand before get one of their facts' objects acted on: a skeleton that moves both
    boxes in front of a target frees it no more than one that moves either (clutter: each
    closes every side but one), and summing their blame ranked "move every blamed box"
    first, the longest skeleton of all; ties keep the source's order (its cheapest first)."""
    acted = skeleton.acted_on
    obstructions = getattr(blame, "obstructions", None)
    if obstructions:
        freed = {ob.before if ob.before is not None else ob.fact for ob in obstructions
                 if any(a in acted for a in ob.fact[1:])}
        total = len(freed)
    else:
        total = sum(blame[o] for o in acted if o in blame)
    first = next((i for i, a in enumerate(skeleton.actions) if any(x in blame for x in a.args)),
                 len(skeleton.actions))
    return (total, -first) if total else (0, 0)


def _close_refuted(root: Node, refuted: set, source: _Skeletons) -> None:
    """Branches whose skeleton counts on a refuted step are closed, subtree and all. One that
    counts on a generator on real inputs that gave nothing can never be bound; one that
    counts on a refuted test (only very likely false) comes back as a new branch once every
    other skeleton is open (`source.later`), so nothing is lost."""
    for branch in root.children:
        if not branch.alive:
            continue
        hit = refutations_in(branch.branch.skeleton) & refuted
        if hit:
            for node in branch.walk():
                node.alive = False
                node.exhausted = True
            if not any(r.certain for r in hit):
                source.later(branch.branch.skeleton)


def search(skeletons: Iterable[Skeleton], runner: StepRunner, policy: Policy,
           rng: np.random.Generator, config: SearchConfig = SearchConfig(),
           time_limit: float = 60.0, clock: Callable[[], float] = time.monotonic) -> SearchResult:
    """Bind one of `skeletons` by the extended Monte-Carlo tree search.

    Only `rng` is drawn from (the same seed and runner give the same tree); only `clock`
    measures time. The budget is checked between iterations: an iteration that has begun
    runs to its terminal.
    """
    start = clock()
    failures = FailureLog(config.max_failure_records)
    ex = Expander(runner, policy, rng, config, failures)
    root = ex.make_root()
    source = _Skeletons(skeletons)
    successes: list[Node] = []
    iterations = 0
    stop: StopReason = "time"
    limit = math.inf if time_limit is None else time_limit
    rounds = 0                      # times the continuous cap was doubled (cap_doublings)
    closed_for = 0                  # refutations the open branches were checked against

    while True:
        if config.max_iterations is not None and iterations >= config.max_iterations:
            stop = "max-iterations"
            break
        if clock() - start >= limit:
            stop = "time"
            break
        branch: Node | None = None
        guided = config.failure_guided and (bool(ex.blame) or bool(ex.blame.refuted))
        fresh = guided and ex.new_blame and source.notice(ex.blame)
        if guided and len(ex.blame.refuted) != closed_for:
            closed_for = len(ex.blame.refuted)
            _close_refuted(root, ex.blame.refuted, source)
        if source.more and (_wants_new_branch(root, root.visits + 1, config.skeleton_widening)
                            or (guided and ex.new_blame
                                and (fresh or source.has_blamed(ex.blame, LOOKAHEAD)))):
            ex.new_blame = False
            skeleton = source.next(ex.blame if guided else None, LOOKAHEAD)
            if skeleton is not None:
                branch = ex.open_branch(root, skeleton)
        if branch is None:
            alive = root.alive_children()
            if not alive:
                wider = _widen_caps(root, config, rounds)
                if wider is None:
                    # No skeleton left because K* ran out of the budget is not "no plan
                    # exists": the budget ended the search.
                    stop = "time" if getattr(skeletons, "budget_ended", False) else "exhausted"
                    break
                config, rounds = wider, rounds + 1
                ex.config = config
                continue
            branch = select_ucb(alive, root.visits + 1, config.root_ucb_c)
        root.visits += 1
        iterations += 1
        path = [root]
        terminal = _descend(branch, ex, config, path)
        backup(path, config)
        root.value = max(c.value for c in root.children)
        root.alive = source.more or any(c.alive for c in root.children)
        if terminal is not None and terminal.success:
            successes.append(terminal)
            if config.stop_at_first_plan:
                stop = "solved"
                break
        # A dead root is handled at the top: no branch to select -> widen the caps or stop.

    best = best_success(successes)
    if best is not None:
        mark_plan_path(best)
    return SearchResult(
        solved=best is not None,
        plan=extract_plan(best) if best is not None else [],
        bindings=dict(best.bindings) if best is not None else {},
        skeleton=best.branch.skeleton if best is not None and best.branch else None,
        iterations=iterations,
        nodes=ex.nodes,
        skeletons_opened=len(root.children),
        failures=Counter(failures.counts),
        failure_records=failures.records,
        time_s=clock() - start,
        stop_reason=stop,
        value=best.value if best is not None else root.value,
        policy=getattr(policy, "name", type(policy).__name__),
        root=root,
        blame=ex.blame,
    )
