"""One PyBullet DIRECT client owned by an object: connect once, disconnect once, `with` support."""
from __future__ import annotations

import pybullet as p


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
