"""Forward kinematics and Jacobian of the arm in numpy, read from the assembled URDF.

PyBullet's own IK (damped least squares, one call per solve) reaches only ~50-75 % of
reachable poses within a millimetre even with restarts, and each call costs several ms.
A chain evaluated in numpy costs ~40 µs, so a Levenberg-Marquardt solve with restarts
(ik.py) is both faster and reliable. The chain is parsed from the same URDF that pybullet
loads, and every solution is re-verified with pybullet's own FK, so the two cannot drift.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def transform(rot: np.ndarray, pos) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = pos
    return t


def quat_matrix(q) -> np.ndarray:
    """3x3 rotation of a pybullet quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_quat(m: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation matrix (Shepperd's method, numerically safe)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    return tuple(float(v) for v in q)


def rotation_error(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector w such that exp(w) r = r_target (world frame)."""
    d = r_target @ r.T
    cos = np.clip((np.trace(d) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    v = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    if angle < 1e-6:
        return 0.5 * v
    if np.pi - angle < 1e-4:
        # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
        axis = np.sqrt(np.clip((np.diag(d) + 1.0) / 2.0, 0.0, None))
        k = int(np.argmax(axis))
        axis[k] = axis[k] if axis[k] > 0 else 1.0
        for i in range(3):
            if i != k:
                axis[i] = np.copysign(axis[i], d[k, i] + d[i, k])
        return angle * axis / np.linalg.norm(axis)
    return angle / (2.0 * np.sin(angle)) * v


def rotation_error_many(r_target: np.ndarray, r: np.ndarray) -> np.ndarray:
    """rotation_error for a stack of rotations r (n, 3, 3) against one target (3, 3)."""
    d = r_target @ r.transpose(0, 2, 1)
    angle = np.arccos(np.clip((d[:, 0, 0] + d[:, 1, 1] + d[:, 2, 2] - 1.0) / 2.0, -1.0, 1.0))
    out = np.empty((len(d), 3))
    out[:, 0] = d[:, 2, 1] - d[:, 1, 2]
    out[:, 1] = d[:, 0, 2] - d[:, 2, 0]
    out[:, 2] = d[:, 1, 0] - d[:, 0, 1]
    small = angle < 1e-6
    out *= np.where(small, 0.5, angle / (2.0 * np.sin(np.where(small, 1.0, angle))))[:, None]
    for i in np.flatnonzero(angle > np.pi - 1e-4):     # rare: the scalar rule near pi
        out[i] = rotation_error(r_target, r[i])
    return out


class ArmChain:
    """The serial chain from the robot's root link to a tip link, q = the revolute joints in order.

    Fixed joints are folded into the next revolute joint's origin (or the tip transform), and
    revolute axes must be z (true for the Panda), so FK is 8 small matmuls plus column turns.
    """

    def __init__(self, urdf_text: str, tip_link: str, root_link: str = "base_footprint") -> None:
        root = ET.fromstring(urdf_text)
        by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
        chain = []
        link = tip_link
        while link != root_link:
            j = by_child[link]
            chain.append(j)
            link = j.find("parent").get("link")
        chain.reverse()
        origins: list[np.ndarray] = []
        names: list[str] = []
        pending = np.eye(4)
        for j in chain:
            org = j.find("origin")
            xyz = [float(v) for v in (org.get("xyz", "0 0 0") if org is not None else "0 0 0").split()]
            rpy = [float(v) for v in (org.get("rpy", "0 0 0") if org is not None else "0 0 0").split()]
            pending = pending @ transform(rpy_matrix(*rpy), xyz)
            if j.get("type") in ("revolute", "continuous"):
                ax = j.find("axis")
                axis = [float(v) for v in (ax.get("xyz") if ax is not None else "1 0 0").split()]
                if not np.allclose(axis, [0, 0, 1]):
                    raise ValueError(f"joint {j.get('name')}: only z axes are supported")
                origins.append(pending)
                names.append(j.get("name"))
                pending = np.eye(4)
            elif j.get("type") != "fixed":
                raise ValueError(f"joint {j.get('name')}: type {j.get('type')} in the arm chain")
        self.origins = tuple(origins)
        self._origin_stack = np.array(origins)          # (dof, 4, 4), for fk_jacobian_many
        self.tip = pending
        self.joint_names = tuple(names)
        self.dof = len(names)
        # Row-major 3x3 + translation per step; the last entry is the fixed tip transform.
        self._flat = tuple(tuple(float(v) for v in (*t[:3, :3].ravel(), *t[:3, 3]))
                           for t in (*origins, pending))

    def fk(self, q) -> tuple[np.ndarray, list, list]:
        """Tip pose (4x4) and, per revolute joint, its axis and position (lists of 3-tuples).

        Written with Python floats: for 3x3 blocks this is ~5x faster than numpy calls.
        """
        axes = []
        points = []
        # Running transform: rotation rows (a..i) and translation (x, y, z).
        a, b, c_, d, e, f, g, h, i_, x, y, z = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0
        for k, o in enumerate(self._flat):
            oa, ob, oc, od, oe, of, og, oh, oi, ox, oy, oz = o
            x, y, z = a * ox + b * oy + c_ * oz + x, d * ox + e * oy + f * oz + y, g * ox + h * oy + i_ * oz + z
            a, b, c_, d, e, f, g, h, i_ = (a * oa + b * od + c_ * og, a * ob + b * oe + c_ * oh, a * oc + b * of + c_ * oi,
                                           d * oa + e * od + f * og, d * ob + e * oe + f * oh, d * oc + e * of + f * oi,
                                           g * oa + h * od + i_ * og, g * ob + h * oe + i_ * oh, g * oc + h * of + i_ * oi)
            if k == self.dof:
                break
            axes.append((c_, f, i_))
            points.append((x, y, z))
            cq, sq = math.cos(q[k]), math.sin(q[k])
            a, b = cq * a + sq * b, cq * b - sq * a
            d, e = cq * d + sq * e, cq * e - sq * d
            g, h = cq * g + sq * h, cq * h - sq * g
        tip = np.array([[a, b, c_, x], [d, e, f, y], [g, h, i_, z], [0.0, 0.0, 0.0, 1.0]])
        return tip, axes, points

    def fk_jacobian(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Tip pose (4x4) and the 6 x dof geometric Jacobian (linear rows first), root frame."""
        tip, axes, points = self.fk(q)
        px, py, pz = tip[0, 3], tip[1, 3], tip[2, 3]
        rows = [[], [], [], [], [], []]
        for (ax, ay, az), (qx, qy, qz) in zip(axes, points):
            rx, ry, rz = px - qx, py - qy, pz - qz
            rows[0].append(ay * rz - az * ry)
            rows[1].append(az * rx - ax * rz)
            rows[2].append(ax * ry - ay * rx)
            rows[3].append(ax)
            rows[4].append(ay)
            rows[5].append(az)
        return tip, np.array(rows)

    def fk_jacobian_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """fk_jacobian for n configurations at once, q (n, dof): tip rotations (n, 3, 3), tip
        positions (n, 3), Jacobians (n, 6, dof). For the IK's restarts, whose descents are
        independent: a few numpy calls per link for all of them instead of n Python loops.

        Joint k's frame after its turn, T_k = T_(k-1) O_k Rz(q_k), still has the joint's axis
        as its z column and its origin as its translation (a turn about z keeps both)."""
        q = np.asarray(q, dtype=float)
        n = len(q)
        c, s = np.cos(q), np.sin(q)
        turn = np.zeros((n, self.dof, 4, 4))
        turn[:, :, 0, 0] = c
        turn[:, :, 1, 1] = c
        turn[:, :, 0, 1] = -s
        turn[:, :, 1, 0] = s
        turn[:, :, 2, 2] = 1.0
        turn[:, :, 3, 3] = 1.0
        steps = self._origin_stack @ turn                      # (n, dof, 4, 4): O_k Rz(q_k)
        frames = np.empty((n, self.dof, 4, 4))
        t = steps[:, 0]
        frames[:, 0] = t
        for k in range(1, self.dof):
            t = t @ steps[:, k]
            frames[:, k] = t
        tip = t @ self.tip
        axes, points = frames[:, :, :3, 2], frames[:, :, :3, 3]
        r = tip[:, None, :3, 3] - points
        ax, ay, az = axes[:, :, 0], axes[:, :, 1], axes[:, :, 2]
        rx, ry, rz = r[:, :, 0], r[:, :, 1], r[:, :, 2]
        jac = np.empty((n, 6, self.dof))
        jac[:, 0] = ay * rz - az * ry              # axis x (tip - joint), written out: np.cross
        jac[:, 1] = az * rx - ax * rz              # costs more than the rest of the chain here
        jac[:, 2] = ax * ry - ay * rx
        jac[:, 3], jac[:, 4], jac[:, 5] = ax, ay, az
        return tip[:, :3, :3], tip[:, :3, 3], jac
