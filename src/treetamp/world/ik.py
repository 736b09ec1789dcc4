"""Reliable arm IK: damped least squares on the numpy chain, with seeded random restarts.

Why not pybullet.calculateInverseKinematics: at its defaults it misses by centimetres,
and even with many iterations and restarts it solved ~75 % of reachable poses at ~8 ms
each on this robot. This solver converges quadratically from a good seed, clamps to the
joint limits every step, gives up early on a stalled attempt, and restarts from
generator-drawn seeds. Callers (the IK stream) verify the result with pybullet FK and
collision checks, and ask for more restarts when a solution collides.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Iterator

import numpy as np

from treetamp.world.kinematics import ArmChain, rotation_error, rotation_error_many

POS_TOL = 5e-4          # m: far below the 5 mm the streams promise
ROT_TOL = np.radians(0.25)
ROT_WEIGHT = 0.5        # m per rad: orientation errors count like 50 cm lever arms
MAX_STEP = 0.8          # rad: tuned on random poses (0.25-0.8 tried; 0.8 fastest, same success)
DAMPING = 1e-4
SELF_MOTION = (0.4, -0.4, 0.8, -0.8)   # rad along the null space, nearest first
SELF_MOTION_ITER = 20                  # a self-motion start is near the target already


@dataclass(frozen=True)
class IKResult:
    q: tuple[float, ...]
    pos_err: float
    rot_err: float
    iterations: int


class ArmIK:
    def __init__(self, chain: ArmChain, lower, upper, margin: float = 1e-3) -> None:
        self.chain = chain
        self.lower = np.asarray(lower, dtype=float) + margin
        self.upper = np.asarray(upper, dtype=float) - margin
        self.iterations = 0        # totals, for counters and the benchmark
        self.solves = 0

    def solve_once(self, target: np.ndarray, q0, max_iter: int = 60) -> IKResult | None:
        """One damped-least-squares descent from q0 to the 4x4 target (chain root frame)."""
        self.solves += 1
        q = np.clip(np.asarray(q0, dtype=float), self.lower, self.upper)
        p_t, r_t = target[:3, 3], target[:3, :3]
        best = np.inf
        stall = 0
        eye = DAMPING * np.eye(6)
        for it in range(max_iter):
            tip, jac = self.chain.fk_jacobian(q)
            ep = p_t - tip[:3, 3]
            er = rotation_error(r_t, tip[:3, :3])
            pe, re = float(np.sqrt(ep @ ep)), float(np.sqrt(er @ er))
            if pe < POS_TOL and re < ROT_TOL:
                self.iterations += it
                return IKResult(tuple(float(v) for v in q), pe, re, it)
            err = pe + ROT_WEIGHT * re
            if err < 0.9 * best:
                best, stall = err, 0
            else:
                stall += 1
                if stall >= 8:       # stuck against a limit or in a local minimum: restart
                    break
            e = np.concatenate([ep, ROT_WEIGHT * er])
            jac[3:] *= ROT_WEIGHT
            dq = jac.T @ np.linalg.solve(jac @ jac.T + eye, e)
            n = float(np.sqrt(dq @ dq))
            if n > MAX_STEP:
                dq *= MAX_STEP / n
            q = np.clip(q + dq, self.lower, self.upper)
        self.iterations += max_iter
        return None

    def solve_many(self, target: np.ndarray, q0s, max_iter: int = 60) -> list[IKResult | None]:
        """solve_once from each row of q0s (n, dof), all descents in one numpy pass per
        iteration: the same rule step by step (the same results up to rounding), for the
        restarts a caller would run one after another anyway. A zero label's IK tries all 14
        starts and their self-motions: ~1.2 ms a descent alone, ~0.1 ms each here."""
        q = np.clip(np.atleast_2d(np.asarray(q0s, dtype=float)), self.lower, self.upper)
        n = len(q)
        self.solves += n
        p_t, r_t = target[:3, 3], target[:3, :3]
        out: list[IKResult | None] = [None] * n
        # The rows still descending, kept compact: their original index, best error, stall.
        idx = np.arange(n)
        best = np.full(n, np.inf)
        stall = np.zeros(n, dtype=int)
        eye = DAMPING * np.eye(6)
        for it in range(max_iter):
            rot, tip, jac = self.chain.fk_jacobian_many(q)
            ep = p_t - tip
            er = rotation_error_many(r_t, rot)
            pe, re = np.sqrt((ep * ep).sum(axis=1)), np.sqrt((er * er).sum(axis=1))
            done = (pe < POS_TOL) & (re < ROT_TOL)
            err = pe + ROT_WEIGHT * re
            better = err < 0.9 * best
            best = np.where(better, err, best)
            stall = np.where(better, 0, stall + 1)
            stuck = ~done & (stall >= 8)
            if done.any() or stuck.any():
                for j in np.flatnonzero(done):
                    out[idx[j]] = IKResult(tuple(float(v) for v in q[j]), float(pe[j]), float(re[j]), it)
                self.iterations += it * int(done.sum()) + max_iter * int(stuck.sum())
                keep = ~done & ~stuck
                if not keep.any():
                    return out
                idx, q, best, stall, ep, er, jac = idx[keep], q[keep], best[keep], stall[keep], ep[keep], er[keep], jac[keep]
            e = np.concatenate([ep, ROT_WEIGHT * er], axis=1)
            jac[:, 3:] *= ROT_WEIGHT
            jt = jac.transpose(0, 2, 1)
            dq = (jt @ np.linalg.solve(jac @ jt + eye, e[:, :, None]))[:, :, 0]
            norm = np.sqrt((dq * dq).sum(axis=1))
            dq *= np.where(norm > MAX_STEP, MAX_STEP / np.maximum(norm, 1e-300), 1.0)[:, None]
            q = np.clip(q + dq, self.lower, self.upper)
        self.iterations += max_iter * len(idx)
        return out

    def restarts(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n uniform starts inside the limits, (n, dof): the values seeds() draws one by one."""
        return rng.uniform(self.lower, self.upper, size=(n, len(self.lower)))

    def self_motion(self, target: np.ndarray, q, steps: Iterable[float] = SELF_MOTION
                    ) -> Iterator[IKResult]:
        """Other solutions for the same target along the arm's self-motion from solution q:
        a step of each size along the Jacobian's null space (one dimension on a 7-joint arm:
        the elbow swinging round the shoulder-wrist line), pulled back onto the target.
        A solution whose elbow hits a table edge usually has a free one a few tenths of a
        radian round that circle, which uniform restarts find only by luck."""
        starts = self.self_motion_starts(q, steps)
        if len(starts):
            yield from (r for r in self.solve_many(target, starts, max_iter=SELF_MOTION_ITER) if r is not None)

    def self_motion_starts(self, q, steps: Iterable[float] = SELF_MOTION) -> np.ndarray:
        """self_motion's starts from solution q, (len(steps), dof); none on a 6-joint arm."""
        q = np.asarray(q, dtype=float)
        _, jac = self.chain.fk_jacobian(q)
        jac[3:] *= ROT_WEIGHT
        if jac.shape[1] <= 6:
            return np.empty((0, len(q)))
        null = np.linalg.svd(jac)[2][-1]
        return np.array([q + step * null for step in steps]).reshape(-1, len(q))

    def solutions(self, target: np.ndarray, rng: np.random.Generator, first: Iterable, restarts: int,
                  collides: Callable[[tuple[float, ...]], bool]) -> Iterator[IKResult]:
        """Every solution from the `first` starts one by one, then from `restarts` uniform
        ones; after a solution that `collides`, the free ones round its self-motion. The
        restarts, reached only when the first starts did not serve (a zero label's every
        base), and all their self-motions descend as stacks (solve_many); the solutions come
        out in the one-by-one order."""
        for q0 in first:
            res = self.solve_once(target, np.asarray(q0, dtype=float))
            if res is not None:
                yield res
                if collides(res.q):
                    yield from (r for r in self.self_motion(target, res.q) if not collides(r.q))
        found = [r for r in self.solve_many(target, self.restarts(rng, restarts)) if r is not None]
        starts = [self.self_motion_starts(r.q) if collides(r.q) else np.empty((0, len(self.lower)))
                  for r in found]
        rows = np.concatenate(starts) if starts else np.empty((0, len(self.lower)))
        moved = iter(self.solve_many(target, rows, max_iter=SELF_MOTION_ITER) if len(rows) else ())
        for res, own in zip(found, starts):
            yield res
            for m in [next(moved) for _ in range(len(own))]:
                if m is not None and not collides(m.q):
                    yield m

    def seeds(self, rng: np.random.Generator, first: Iterable = (), restarts: int = 20) -> Iterator[np.ndarray]:
        """The given seeds first, then `restarts` uniform draws inside the limits."""
        for q in first:
            yield np.asarray(q, dtype=float)
        for _ in range(restarts):
            yield rng.uniform(self.lower, self.upper)

    def solve(self, target: np.ndarray, rng: np.random.Generator, first: Iterable = (),
              restarts: int = 20, accept: Callable[[tuple[float, ...]], bool] | None = None
              ) -> IKResult | None:
        """First solution that `accept` (e.g. collision-free) approves, or None."""
        for q0 in self.seeds(rng, first, restarts):
            res = self.solve_once(target, q0)
            if res is not None and (accept is None or accept(res.q)):
                return res
        return None
