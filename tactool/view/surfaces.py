"""Face geometry for the 3D scene and the true profiles, from the simulator's own face definitions,
and the fingertip paths by forward kinematics of its hand model, both in numpy (no PyBullet).

A recording of a face the simulator does not know (a device session's own label), or of another
hand, is still viewed, only without the surface, the true profiles or the fingertip paths.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import numpy as np

from tactool.errors import InputError
from tactool.session import Experiment, Session
from tactool.sim import faces, hand  # numpy only: PyBullet is loaded when a simulator is made
from tactool.view import kinematics

log = logging.getLogger(__name__)


@functools.cache
def _face(label: str) -> faces.FaceModel | None:
    try:
        return faces.load_face(label)
    except InputError as exc:  # an unknown face name (a device session's own label)
        log.debug("no face definition for %r: %s", label, exc)
        return None


def face_mesh(label: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The face surface as (vertices (V, 3) metres, triangles (T, 3) int), or None if unknown."""
    face = _face(label)
    if face is None:
        return None
    vertices, triangles = face.mesh()
    return np.asarray(vertices, dtype=np.float64), np.asarray(triangles, dtype=np.uint32)


def true_profile(label: str, offset_m: float, z_m: np.ndarray) -> np.ndarray | None:
    """Depth of the face surface along the vertical line at horizontal ``offset_m``, metres,
    at heights ``z_m`` (G,); None for a face the simulator does not know."""
    face = _face(label)
    if face is None:
        return None
    z = np.asarray(z_m, dtype=np.float64)
    return np.asarray(face.depth(np.full_like(z, offset_m), z), dtype=np.float64)


@functools.cache
def _hand_urdf() -> Path | None:
    """The hand model's URDF from icub-models (read as XML: no PyBullet), or None without it."""
    try:
        import icub_models

        return Path(icub_models.get_model_file(hand.MODEL))
    except Exception as exc:  # no icub-models: the hand path is shown instead
        log.info("no hand model (%s): fingertip paths are not shown", exc)
        return None


#: Fingertip pad centres over time: ``(t_ns (N,), positions (N, F, 3) metres)``.
Fingertips = tuple[np.ndarray, np.ndarray]


def compute_fingertips(session: Session) -> Fingertips | None:
    """Fingertip pad centres over time, ``(t_ns (N,), positions (N, F, 3) metres)``, by forward
    kinematics of the simulator's own hand model (its URDF, in numpy: :mod:`tactool.view.kinematics`)
    from the recorded hand pose and joint angles. Computed from the recording at every call
    (about a millisecond for a 10 s scan); :func:`tactool.view.build_recording` computes it
    once per session and hands it on.

    None when the recording is not from that hand model (a device, another simulator): then
    only the hand's path is shown."""
    if session.meta.experiment is not Experiment.FACE_SCAN or not len(session.joint_t) or len(session.pose_t) < 2:
        return None
    if session.meta.params.get("hand_model") != hand.MODEL or tuple(session.joint_names) != hand.JOINT_NAMES:
        return None
    urdf = _hand_urdf()
    if urdf is None:
        return None
    t = session.joint_t
    order = np.argsort(session.pose_t)
    pose_t = session.pose_t[order]
    base = np.column_stack([np.interp(t, pose_t, session.position[order, k]) for k in range(3)])
    nearest = np.clip(np.searchsorted(pose_t, t), 0, len(pose_t) - 1)
    if len(session.orientation):
        orientation = session.orientation[order][nearest]
    else:
        orientation = np.tile(hand.HAND_ORIENTATION, (len(t), 1))
    # the recorded pose is the palm link's frame; the pad centre is a fixed point of each fingertip link
    links = [hand.FINGERTIP_LINK[f] for f in hand.FINGERS]
    poses = kinematics.link_poses(
        urdf,
        links,
        base,
        np.asarray(orientation, dtype=np.float64),
        hand.JOINT_NAMES,
        np.asarray(session.joint_position, dtype=np.float64),
    )  # (N, F, 4, 4)
    pads = poses[..., :3, :3] @ hand.PAD_ORIGIN_IN_LINK + poses[..., :3, 3]  # (N, F, 3)
    return t, pads
