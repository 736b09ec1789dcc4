"""The mobile manipulator: pybullet_data's Franka Panda mounted on a box-shaped holonomic base.

The robot is assembled at run time: the Panda URDF that `pybullet_data` ships is read,
its mesh paths made absolute, a `base_footprint` root link (a real collision box) and a
fixed mount joint are added, and the result is written to a cache file outside the repo.
Visual meshes are dropped by default: they are 1-2 MB each and make loading ~10x slower,
and nothing in planning renders the robot (DESIGN §7).

The base moves by resetting the root pose (x, y, yaw); it is loaded with useFixedBase
so that physics never moves it. Only the 7 arm joints and the 2 fingers are movable.
"""
from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pybullet_data

# Footprint box of the base (x forward), its top is where the arm is mounted.
BASE_SIZE = (0.50, 0.50, 0.40)
MOUNT_XY = (0.10, 0.0)          # arm mount on top of the footprint, slightly forward
MOUNT_Z = BASE_SIZE[2]
SHOULDER_Z = MOUNT_Z + 0.333    # height of panda_joint2 above the floor
FINGER_OPEN = 0.04              # per finger; 8 cm between the fingers
MAX_OPENING = 2 * FINGER_OPEN

# Arm folded backwards inside the outline of the footprint (|x|, |y| < 0.21 m, top 1.13 m):
# how the base drives, so that a free footprint means a free robot.
TUCKED = (2.9, 0.0, 0.0, -3.0, 0.0, 0.1, 0.785)
# Rest posture for the IK null space: elbow up, hand in front of the robot.
READY = (0.0, -0.6, 0.0, -2.2, 0.0, 1.7, 0.785)

ARM_JOINT_NAMES = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINT_NAMES = ("panda_finger_joint1", "panda_finger_joint2")
TCP_LINK = "panda_grasptarget"     # between the fingertips, 10.5 cm in front of the hand
GRIPPER_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
HAND_LINKS = ("panda_link7", "panda_link8") + GRIPPER_LINKS


@dataclass(frozen=True)
class RobotModel:
    """Indices into the loaded body; filled in from the URDF by `robot_model`."""

    urdf: str
    arm_joints: tuple[int, ...]
    finger_joints: tuple[int, ...]
    tcp_link: int
    gripper_links: tuple[int, ...]
    hand_links: tuple[int, ...]
    link_names: tuple[str, ...]          # index -> name; -1 is base_footprint
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def link_name(self, link: int) -> str:
        return "base_footprint" if link < 0 else self.link_names[link]


def _panda_urdf() -> Path:
    return Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def assemble_urdf(visual: bool = False) -> str:
    """URDF text of the mobile manipulator, built from the installed Panda."""
    src = _panda_urdf()
    mesh_dir = src.parent
    root = ET.parse(src).getroot()
    for link in root.findall("link"):
        if not visual:
            for vis in link.findall("visual"):
                link.remove(vis)
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            mesh.set("filename", str(mesh_dir / name[len("package://"):]))
    sx, sy, sz = BASE_SIZE
    base = ET.Element("link", name="base_footprint")
    inertial = ET.SubElement(base, "inertial")
    ET.SubElement(inertial, "mass", value="50")
    ET.SubElement(inertial, "inertia", ixx="1", ixy="0", ixz="0", iyy="1", iyz="0", izz="1")
    for tag in ("collision", "visual"):   # the footprint is cheap to draw
        el = ET.SubElement(base, tag)
        ET.SubElement(el, "origin", xyz=f"0 0 {sz / 2}", rpy="0 0 0")
        geom = ET.SubElement(el, "geometry")
        ET.SubElement(geom, "box", size=f"{sx} {sy} {sz}")
    mount = ET.Element("joint", name="base_mount", type="fixed")
    ET.SubElement(mount, "parent", link="base_footprint")
    ET.SubElement(mount, "child", link="panda_link0")
    ET.SubElement(mount, "origin", xyz=f"{MOUNT_XY[0]} {MOUNT_XY[1]} {MOUNT_Z}", rpy="0 0 0")
    # The root link must come first for pybullet's URDF reader.
    root.insert(0, base)
    root.insert(1, mount)
    root.set("name", "treetamp_mobile_panda")
    return ET.tostring(root, encoding="unicode")


@functools.lru_cache(maxsize=None)
def robot_urdf_path(visual: bool = False) -> str:
    """Write the assembled URDF once per content into the temp dir and return its path."""
    return _cached(assemble_urdf(visual), "robot")


def _cached(text: str, kind: str) -> str:
    """Write text once per content into the temp dir (never into the repo); return the path."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / f"treetamp-{kind}-{digest}.urdf"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)      # atomic: concurrent workers never read half a file
    return str(path)


def robot_model(p, body: int, urdf: str, cid: int) -> RobotModel:
    """Read joint and link indices of a loaded robot body."""
    names, arm, fingers, lower, upper = [], [], [], [], []
    by_name: dict[str, int] = {}
    for j in range(p.getNumJoints(body, physicsClientId=cid)):
        info = p.getJointInfo(body, j, physicsClientId=cid)
        jname, lname = info[1].decode(), info[12].decode()
        names.append(lname)
        by_name[jname] = j
        by_name[lname] = j
    for n in ARM_JOINT_NAMES:
        j = by_name[n]
        info = p.getJointInfo(body, j, physicsClientId=cid)
        arm.append(j)
        lower.append(info[8])
        upper.append(info[9])
    fingers = [by_name[n] for n in FINGER_JOINT_NAMES]
    return RobotModel(
        urdf=urdf, arm_joints=tuple(arm), finger_joints=tuple(fingers),
        tcp_link=by_name[TCP_LINK], gripper_links=tuple(by_name[n] for n in GRIPPER_LINKS),
        hand_links=tuple(by_name[n] for n in HAND_LINKS), link_names=tuple(names),
        lower=tuple(lower), upper=tuple(upper))


GRIPPER_PROBE_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger", TCP_LINK)


def assemble_gripper_urdf() -> str:
    """A free-floating copy of the hand and fingers (root panda_hand).

    The grasp stream puts it at a grasp and its pre-grasp to reject grasps that no arm
    configuration could make (a wall right behind the box face) before running IK."""
    root = ET.fromstring(assemble_urdf(visual=False))
    for link in list(root.findall("link")):
        if link.get("name") not in GRIPPER_PROBE_LINKS:
            root.remove(link)
    for joint in list(root.findall("joint")):
        if joint.find("child").get("link") not in GRIPPER_PROBE_LINKS[1:]:
            root.remove(joint)
    for link in root.findall("link"):
        if link.get("name") == "panda_hand":
            # Root pose = inertial frame in pybullet: put it at the link frame.
            for org in link.find("inertial").findall("origin"):
                org.set("xyz", "0 0 0")
    root.set("name", "treetamp_gripper_probe")
    return ET.tostring(root, encoding="unicode")


@functools.lru_cache(maxsize=None)
def gripper_urdf_path() -> str:
    return _cached(assemble_gripper_urdf(), "gripper")
