"""The iCub left hand (``left_hand_mk3`` of the icub-models package) in PyBullet.

The URDF's ``package://iCub/...`` mesh paths are resolved by writing a patched copy into a
cache folder. The patched copy drops the ``<collision>`` elements: the hand touches the face
only through the fingertip skin model (tactool.sim.taxels), so PyBullet has no contacts to
find, and loading is 5x faster without the collision meshes.

The URDF gives every link a placeholder inertia of 0.01 kg m^2 (far too large for a finger
phalanx), so :func:`load_hand` replaces the finger links' inertias with values that stand for
the phalanx plus the reflected inertia of its tendon-driven motor (see docs/faces.md).
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactool.errors import TactoolError
from tactool.sim._bullet import pybullet

MODEL = "left_hand_mk3"

FINGERS: tuple[str, ...] = ("index", "middle")

#: The joints published on /hand/joint_states, in this order (rad).
JOINT_NAMES: tuple[str, ...] = (
    "l_hand_index_proximal_joint",
    "l_hand_index_distal_joint",
    "l_hand_medium_proximal_joint",
    "l_hand_medium_distal_joint",
)
PROXIMAL = {"index": "l_hand_index_proximal_joint", "middle": "l_hand_medium_proximal_joint"}
DISTAL = {"index": "l_hand_index_distal_joint", "middle": "l_hand_medium_distal_joint"}
FINGERTIP_LINK = {"index": "l_hand_index_fingertip_link", "middle": "l_hand_medium_fingertip_link"}

#: Fingers that are held still, out of contact, at these angles (rad): the little finger
#: (which carries the ring finger on the real hand) fully extended, in the palm's plane; the
#: thumb folded against the side of the palm, away from the face.
HELD: dict[str, float] = {
    "l_hand_pinky_proximal_joint": 0.0,
    "l_hand_pinky_distal_joint": 0.0,
    "l_hand_index_adduction_joint": 0.0,
    "l_hand_metacarpus_joint": 0.0,
    "l_hand_thumb_rotation_joint": 0.0,
    "l_hand_thumb_proximal_joint": 0.0,
    "l_hand_thumb_distal_joint": 0.0,
}

#: The mk3 hand drives each finger's distal joint from its proximal one through a linkage;
#: a linear coupling with the ratio of the two joints' ranges (105.3 deg / 95 deg) stands in.
DISTAL_COUPLING = 1.837831702350029 / 1.6580627893946132

#: The fingertip frame of tactool.sim.layout (origin at the pad centre on the surface, x
#: towards the tip, z the pad's outward normal) in the URDF's fingertip link frame: the link's
#: x runs along the finger from the distal joint, +z is the palmar side (the side the finger
#: flexes towards). The pad centre is where the distal mesh's palmar surface is highest,
#: 26 mm from the distal joint and 5.5 mm above the link's x axis; the axes are the link's.
PAD_ORIGIN_IN_LINK = np.array([0.026, 0.0, 0.0055])

#: Hand orientation in the face frame (quaternion x, y, z, w): the palm's x (towards the
#: fingers) points up (+z), its z (the back of the hand) towards +y, so the palm faces the face.
HAND_ORIENTATION = (-0.5, -0.5, -0.5, 0.5)

#: Effective inertias (kg m^2, link axes) of the finger links: the phalanx's own inertia is
#: ~1e-6; the rest about the flexion axis (link y) stands for the reflected motor inertia.
LINK_INERTIA = {
    "medial": (2e-6, 4e-4, 2e-6),
    "fingertip": (1e-6, 1e-4, 1e-6),
    "other": (1e-5, 1e-5, 1e-5),
}


@functools.cache
def hand_urdf() -> Path:
    """The patched URDF of the iCub left hand: absolute mesh paths, no collision elements."""
    try:
        import icub_models
    except ImportError as exc:  # a declared dependency; only a broken install lands here
        raise TactoolError(f"the icub-models package is not installed: {exc}") from None
    source = Path(icub_models.get_model_file(MODEL))
    # get_models_path() is .../share/iCub/robots; package://iCub/ is .../share/iCub/.
    root = Path(icub_models.get_models_path()).parent
    text = source.read_text()
    text = text.replace("package://iCub/", f"{root.as_posix()}/")
    text = re.sub(r"\s*<collision>.*?</collision>", "", text, flags=re.S)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"tactool-{MODEL}-{digest}"
    path = folder / "model.urdf"
    if not path.exists():
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return path


@dataclass
class Hand:
    """A loaded hand: PyBullet client and body ids, joint and link indices by name."""

    client: int
    body: int
    joints: dict[str, int]
    links: dict[str, int]

    def joint_ids(self, names: tuple[str, ...] | list[str]) -> list[int]:
        return [self.joints[n] for n in names]


def load_hand(client: int, position: np.ndarray) -> Hand:
    """Load the hand as a fixed-base body at ``position`` (m) with :data:`HAND_ORIENTATION`.

    Every joint's built-in velocity motor is switched off (the proximal joints are then
    driven in torque), held joints are set to :data:`HELD`, link inertias to
    :data:`LINK_INERTIA`, and the URDF's joint damping (1 N m s/rad) is removed: the
    simulation applies its own viscous joint friction.
    """
    p = pybullet()

    body = p.loadURDF(str(hand_urdf()), basePosition=list(position), baseOrientation=HAND_ORIENTATION,
                      useFixedBase=True, physicsClientId=client)  # fmt: skip
    joints: dict[str, int] = {}
    links: dict[str, int] = {}
    for i in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, i, physicsClientId=client)
        joints[info[1].decode()] = i
        links[info[12].decode()] = i
    for name, i in links.items():
        kind = "medial" if "medial" in name else "fingertip" if "fingertip" in name else "other"
        p.changeDynamics(body, i, localInertiaDiagonal=LINK_INERTIA[kind], jointDamping=0.0,
                         linearDamping=0.0, angularDamping=0.0, physicsClientId=client)  # fmt: skip
    ids = list(joints.values())
    p.setJointMotorControlArray(body, ids, p.VELOCITY_CONTROL, forces=[0.0] * len(ids), physicsClientId=client)
    for name, q in HELD.items():
        p.resetJointState(body, joints[name], q, physicsClientId=client)
    held = [joints[n] for n in HELD]
    p.setJointMotorControlArray(body, held, p.POSITION_CONTROL, targetPositions=list(HELD.values()),
                                forces=[5.0] * len(held), physicsClientId=client)  # fmt: skip
    return Hand(client, body, joints, links)
