"""The four faces of the face paper as surfaces, from the parametric data in ``data/faces.json``.

Pure numpy, so that the simulation, ``tactool view`` and tests evaluate the same surface.

Face frame (metres): x across the face (0 on the midline), z vertical (0 at the bottom of the
chin, ``height`` at the hairline), y towards the hand. The surface is ``y = depth(x, z)``:
the front half of an ellipsoid (the head) plus Gaussian features (forehead, brow, eye sockets,
nose, mouth, chin). See docs/faces.md for the dimensions.

Example::

    face = load_face("Doll1")
    y = face.depth(0.0, np.linspace(0, face.height, 140))  # midline profile, (140,)
    vertices, triangles = face.mesh(60, 80)  # (V, 3) xyz, (T, 3) int
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from tactool.errors import InputError

DATA = Path(__file__).with_name("data")

#: The faces of the paper, in its order.
FACE_NAMES: tuple[str, ...] = ("Doll1", "Doll2", "Robota", "HOAP")


@dataclass(frozen=True)
class Feature:
    """One bump (amplitude > 0) or hollow (< 0) of the face, all lengths in metres.

    Height ``amplitude * exp(-0.5 * q**(exponent/2))`` with
    ``q = ((x-x0)/sx)**2 + ((z-z0)/sz)**2``; ``mirror`` places a copy at ``-x0``.
    """

    name: str
    amplitude: float
    x0: float
    z0: float
    sx: float
    sz: float
    exponent: float = 2.0
    mirror: bool = False

    def height(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        dz = ((z - self.z0) / self.sz) ** 2
        out = self._bump(((x - self.x0) / self.sx) ** 2 + dz)
        if self.mirror:
            out = out + self._bump(((x + self.x0) / self.sx) ** 2 + dz)
        return self.amplitude * out

    def _bump(self, q: np.ndarray) -> np.ndarray:
        return np.exp(-0.5 * q) if self.exponent == 2.0 else np.exp(-0.5 * q ** (self.exponent / 2.0))


@dataclass(frozen=True)
class FaceModel:
    """A face surface ``y = depth(x, z)`` (metres, face frame; see the module docstring).

    ``width`` and ``height`` are the scanned size of the face (m); ``head_center_z`` and
    ``semi_axes`` = (a, b, c) the head ellipsoid's centre height and semi-axes along x, z, y;
    ``hand_face_distance`` the nominal gap (m) between the hand's frame and the head's apex
    plane ``y = c`` during a scan.
    """

    name: str
    description: str
    width: float
    height: float
    head_center_z: float
    semi_axes: tuple[float, float, float]
    features: tuple[Feature, ...]
    hand_face_distance: float

    @property
    def apex(self) -> float:
        """y of the head ellipsoid's front, metres: the reference plane of hand–face distances."""
        return self.semi_axes[2]

    @functools.cached_property
    def _terms(self) -> tuple[Any, ...]:
        """The features as arrays, mirrored copies expanded (K of them): amplitudes (K,),
        centres (2, 1, K) and inverse sigmas (2, 1, K) over (x, z), exponents (K,), and whether
        all exponents are 2 (plain Gaussians)."""
        rows = []
        for f in self.features:
            rows.append((f.amplitude, f.x0, f.z0, 1.0 / f.sx, 1.0 / f.sz, f.exponent))
            if f.mirror:
                rows.append((f.amplitude, -f.x0, f.z0, 1.0 / f.sx, 1.0 / f.sz, f.exponent))
        amp, x0, z0, isx, isz, ex = (np.array(col, dtype=np.float64) for col in zip(*rows, strict=True))
        centre = np.stack([x0, z0])[:, None, :]
        inv_sigma = np.stack([isx, isz])[:, None, :]
        return amp, centre, inv_sigma, ex, bool(np.all(ex == 2.0))

    def surface(self, x: np.ndarray | float, z: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Surface y (m) and its slopes dy/dx, dy/dz (dimensionless) at x, z (m), broadcast.

        One vectorised pass over all features (the simulation calls it at every physics step).
        Outside the head ellipsoid's outline the head adds nothing (y = features only).
        """
        x, z = np.broadcast_arrays(np.asarray(x, float), np.asarray(z, float))
        y, gx, gz = self.surface_xz(np.stack([x.ravel(), z.ravel()]))
        return y.reshape(x.shape), gx.reshape(x.shape), gz.reshape(x.shape)

    def surface_xz(self, xz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`surface` at points given as rows x and z of ``xz`` (2, n); returns three (n,)."""
        a, b, c = self.semi_axes
        zc = xz[1] - self.head_center_z
        u = 1.0 - (xz[0] / a) ** 2 - (zc / b) ** 2
        if u.min() > 1e-9:  # the common case: every point in front of the head
            k = c / np.sqrt(u)  # c / sqrt(u): the slopes' common factor
            y = k * u
        else:
            k = np.where(u > 1e-9, c / np.sqrt(np.maximum(u, 1e-9)), 0.0)
            y = k * np.maximum(u, 0.0)
        gx = k * xz[0] * (-1.0 / (a * a))
        gz = k * zc * (-1.0 / (b * b))
        amp, centre, inv_sigma, ex, gaussian = self._terms
        d = (xz[:, :, None] - centre) * inv_sigma  # (2, n, K): offsets in sigmas
        q = (d * d).sum(0)  # (n, K)
        if gaussian:
            g = amp * np.exp(-0.5 * q)
            dgdq = g  # times -0.5, folded into the factor below
            factor = -1.0
        else:
            qp = np.maximum(q, 1e-300) ** (ex * 0.5 - 1.0)  # q**(p/2 - 1)
            g = amp * np.exp(-0.5 * qp * q)
            dgdq = ex * qp * g
            factor = -0.5
        slopes = (dgdq * d * inv_sigma).sum(-1) * factor  # (2, n): d/dx and d/dz of the features
        return y + g.sum(-1), gx + slopes[0], gz + slopes[1]

    def depth(self, x: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
        """Surface y (metres, towards the hand) at face coordinates x, z (metres), broadcast."""
        return self.surface(x, z)[0]

    def mesh(self, nx: int = 60, nz: int = 80, margin: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
        """A triangle mesh of the surface for display.

        Covers x in ±width/2 and z in [0, height], each widened by ``margin`` (a fraction).
        Returns ``vertices`` (nx*nz, 3) as (x, y, z) in metres in the face frame, and
        ``triangles`` (2*(nx-1)*(nz-1), 3) int32 vertex indices, counter-clockwise seen from +y.
        """
        if nx < 2 or nz < 2:
            raise InputError(f"a mesh needs at least 2 x 2 points, got {nx} x {nz}")
        half = 0.5 * self.width * (1 + margin)
        xs = np.linspace(-half, half, nx)
        zs = np.linspace(-margin * self.height, self.height * (1 + margin), nz)
        gx, gz = np.meshgrid(xs, zs, indexing="ij")  # (nx, nz)
        vertices = np.stack([gx, self.depth(gx, gz), gz], axis=-1).reshape(-1, 3)
        i, k = np.meshgrid(np.arange(nx - 1), np.arange(nz - 1), indexing="ij")
        v00 = (i * nz + k).ravel()
        v10, v01, v11 = v00 + nz, v00 + 1, v00 + nz + 1
        # Seen from +y (the hand), x to the right and z up: (v00, v01, v10) turns counter-clockwise.
        triangles = np.concatenate([np.stack([v00, v01, v10], 1), np.stack([v10, v01, v11], 1)])
        return vertices, triangles.astype(np.int32)


def _feature(doc: dict[str, Any]) -> Feature:
    return Feature(
        name=doc["name"],
        amplitude=float(doc["amplitude_m"]),
        x0=float(doc["center_m"][0]),
        z0=float(doc["center_m"][1]),
        sx=float(doc["sigma_m"][0]),
        sz=float(doc["sigma_m"][1]),
        exponent=float(doc.get("exponent", 2.0)),
        mirror=bool(doc.get("mirror", False)),
    )


def _override(feature: Feature, changes: dict[str, Any]) -> Feature:
    """Apply one 'override' entry of faces.json: ``*_scale`` fields multiply, others replace."""
    f = feature
    for key, value in changes.items():
        if key == "amplitude_m":
            f = replace(f, amplitude=float(value))
        elif key == "amplitude_m_scale":
            f = replace(f, amplitude=f.amplitude * float(value))
        elif key == "center_m":
            f = replace(f, x0=float(value[0]), z0=float(value[1]))
        elif key == "sigma_m":
            f = replace(f, sx=float(value[0]), sz=float(value[1]))
        elif key == "sigma_m_scale":
            f = replace(f, sx=f.sx * float(value[0]), sz=f.sz * float(value[1]))
        elif key == "exponent":
            f = replace(f, exponent=float(value))
        else:
            raise InputError(f"faces.json: unknown override field {key!r} for feature {feature.name!r}")
    return f


def _build(name: str, faces: dict[str, Any]) -> FaceModel:
    doc = faces[name]
    if "base" in doc:
        base = _build(doc["base"], faces)
        sx, sz, sy = (float(v) for v in doc.get("scale", (1.0, 1.0, 1.0)))
        a, b, c = base.semi_axes
        features = [
            replace(f, amplitude=f.amplitude * sy, x0=f.x0 * sx, z0=f.z0 * sz, sx=f.sx * sx, sz=f.sz * sz)
            for f in base.features
        ]
        by_name = {f.name: i for i, f in enumerate(features)}
        for fname, changes in doc.get("override", {}).items():
            if fname not in by_name:
                raise InputError(f"faces.json: {name} overrides {fname!r}, which {doc['base']} does not have")
            features[by_name[fname]] = _override(features[by_name[fname]], changes)
        removed = set(doc.get("remove", ()))
        features = [f for f in features if f.name not in removed] + [_feature(f) for f in doc.get("add", ())]
        return FaceModel(
            name=name,
            description=doc.get("description", ""),
            width=base.width * sx,
            height=base.height * sz,
            head_center_z=base.head_center_z * sz,
            semi_axes=(a * sx, b * sz, c * sy),
            features=tuple(features),
            hand_face_distance=float(doc.get("hand_face_distance_m", base.hand_face_distance)),
        )
    head = doc["head"]
    return FaceModel(
        name=name,
        description=doc.get("description", ""),
        width=float(doc["width_m"]),
        height=float(doc["height_m"]),
        head_center_z=float(head["center_z_m"]),
        semi_axes=tuple(float(v) for v in head["semi_axes_m"]),  # type: ignore[arg-type]
        features=tuple(_feature(f) for f in doc["features"]),
        hand_face_distance=float(doc["hand_face_distance_m"]),
    )


@functools.cache
def _faces_doc() -> dict[str, Any]:
    faces: dict[str, Any] = json.loads((DATA / "faces.json").read_text())["faces"]
    return faces


@functools.cache
def load_face(name: str) -> FaceModel:
    """The face called ``name`` (one of :data:`FACE_NAMES`), built from data/faces.json."""
    faces = _faces_doc()
    if name not in faces:
        raise InputError(f"unknown face {name!r}; expected one of {', '.join(FACE_NAMES)}")
    return _build(name, faces)
