"""One PyBullet DIRECT client owned by an object: connect once, disconnect once, `with` support."""
from __future__ import annotations

import math

import pybullet as p

# PyBullet keeps what a removed body leaves behind (its collision and visual shapes, ~3.5 kB a
# body: 60 MB per 1000 reloads of an 18-body scene), so a client that swaps scene after scene
# is replaced after this many; one new client per 250 problems bounds the memory.
RELOADS_PER_CLIENT = 250


def yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    """PyBullet's quaternion (x, y, z, w) of a turn by `yaw` about z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


class BulletClient:
    """Base of everything that holds its own physics client (the World, the feature renderer):
    several may coexist, so every call passes `physicsClientId=self.cid`."""

    cid: int = -1

    def connect(self) -> int:
        self.cid = p.connect(p.DIRECT)
        return self.cid

    def close(self) -> None:
        if self.cid is not None and self.cid >= 0:
            try:
                p.disconnect(physicsClientId=self.cid)
            except p.error:
                pass
            self.cid = -1

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
