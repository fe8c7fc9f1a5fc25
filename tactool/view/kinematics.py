"""Forward kinematics of the simulated hand in numpy, from the hand's URDF (icub-models): where
the fingertip pads were, from the recorded hand pose and joint angles, without PyBullet.

The URDF is a tree of joints, each with an origin (xyz, rpy) in its parent link's frame and, if
revolute, an axis. A link's pose is the product of its chain's joint transforms, from the root
link (the palm, whose frame's origin and orientation the session records on ``/hand/pose``).
Joints that are not recorded are at 0 rad, where the simulator holds them (``tactool.sim.hand.HELD``).
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str  # "revolute", "continuous", "prismatic", "fixed"
    parent: str
    child: str
    origin: np.ndarray  # (4, 4) the child's frame in the parent's at q = 0
    axis: np.ndarray  # (3,) unit vector in the child's frame


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (rad) to a rotation matrix: Rz(yaw) Ry(pitch) Rx(roll). (3,) -> (3, 3)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_angle(axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotations by angles ``q`` (N,) about the unit ``axis`` (3,) (Rodrigues). -> (N, 3, 3)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    q = np.asarray(q, dtype=np.float64)[:, None, None]
    rotations: npt.NDArray[np.float64] = np.eye(3) + np.sin(q) * k + (1.0 - np.cos(q)) * (k @ k)
    return rotations


def quaternion_matrix(xyzw: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) in x, y, z, w order (as on ``/hand/pose``) to rotations (N, 3, 3)."""
    q = np.asarray(xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        1,
    )


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _required(element: ET.Element | None, name: str) -> str:
    """Attribute ``name`` of ``element``, which the URDF format requires (a joint's name and type, its parent
    and child elements' link): present in a valid URDF such as icub-models'."""
    return cast(str, cast(ET.Element, element).get(name))


@functools.cache
def urdf_joints(path: Path) -> dict[str, Joint]:
    """The URDF's joints by child link."""
    root = ET.parse(path).getroot()
    joints: dict[str, Joint] = {}
    for j in root.findall("joint"):
        origin = j.find("origin")
        axis = j.find("axis")
        t = np.eye(4)
        t[:3, :3] = rpy_matrix(_floats(None if origin is None else origin.get("rpy"), "0 0 0"))
        t[:3, 3] = _floats(None if origin is None else origin.get("xyz"), "0 0 0")
        a = _floats(None if axis is None else axis.get("xyz"), "1 0 0")
        child = _required(j.find("child"), "link")
        joints[child] = Joint(
            _required(j, "name"),
            _required(j, "type"),
            _required(j.find("parent"), "link"),
            child,
            t,
            a / np.linalg.norm(a),
        )
    return joints


def chain(joints: dict[str, Joint], link: str) -> list[Joint]:
    """The joints from the root link down to ``link``, root first."""
    out = []
    while link in joints:
        out.append(joints[link])
        link = joints[link].parent
    return out[::-1]


def link_poses(
    urdf: Path,
    links: list[str],
    base_position: np.ndarray,
    base_orientation: np.ndarray,
    joint_names: tuple[str, ...],
    q: np.ndarray,
) -> np.ndarray:
    """World poses (N, L, 4, 4) of ``links`` for root-link poses (N, 3) metres and (N, 4) quaternions
    (x, y, z, w), and joint angles ``q`` (N, J) rad in the order of ``joint_names``."""
    joints = urdf_joints(urdf)
    n = len(base_position)
    base = np.tile(np.eye(4), (n, 1, 1))
    base[:, :3, :3] = quaternion_matrix(base_orientation)
    base[:, :3, 3] = base_position
    column = {name: i for i, name in enumerate(joint_names)}
    out = np.zeros((n, len(links), 4, 4))
    for k, link in enumerate(links):
        t = base.copy()
        for joint in chain(joints, link):
            t = t @ joint.origin
            if joint.kind in ("revolute", "continuous") and joint.name in column:
                rot = np.tile(np.eye(4), (n, 1, 1))
                rot[:, :3, :3] = axis_angle(joint.axis, q[:, column[joint.name]])
                t = t @ rot
            elif joint.kind == "prismatic" and joint.name in column:
                shift = np.tile(np.eye(4), (n, 1, 1))
                shift[:, :3, 3] = joint.axis * q[:, column[joint.name], None]
                t = t @ shift
        out[:, k] = t
    return out
