"""The fingertip skin: contact of the 12 taxel sites with a face, forces and readings 0..255.

Each taxel is a site on the fingertip's outer skin with an outward normal
(tactool.sensor). Against the face surface ``y = depth(x, z)`` a site at depth
``d`` inside the surface, measured along the surface normal ``N`` (first order:
``d = (depth(x, z) - y) / |(-dy/dx, 1, -dy/dz)|``), compresses the skin there by ``d``.

- Force on the finger at the site, along ``N`` (a penalty contact, the skin being the spring):
  ``f = k d + k_core max(0, d - thickness) + b dd/dt``, never pulling, plus Coulomb friction
  ``mu f`` against the site's sliding velocity (smoothed near zero speed).
- Reading: ``255 (1 - exp(-c / d0))`` with ``c = d * max(0, -n . N)``: the compression seen
  along the taxel's own normal ``n`` (a taxel facing away from the surface reads nothing),
  saturating like the capacitive skin once the dielectric is squeezed, then Gaussian sensor
  noise and rounding to integers, clipped to 0..255 (TaxelEncoding.PRESSURE_0_255).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from tactool.sensor import PRESSURE_FULL_SCALE
from tactool.sim.faces import FaceModel


@dataclass(frozen=True)
class SkinModel:
    """Parameters of the skin (SI units; readings in taxel units 0..255)."""

    saturation_depth: float = 0.0010  # d0, m: compression giving 63% of full scale
    stiffness: float = 100.0  # k, N/m per taxel site
    thickness: float = 0.0025  # m of soft skin over the rigid fingertip
    core_stiffness: float = 3000.0  # k_core, N/m: the rigid fingertip once the skin is squeezed flat
    damping: float = 0.3  # b, N s/m per site
    friction: float = 0.15  # mu, aluminium foil on silicone skin
    slip_speed: float = 0.002  # m/s: friction ramps up linearly below this sliding speed
    noise: float = 1.5  # standard deviation of the sensor noise, taxel units

    def as_params(self) -> dict[str, float]:
        return {f"skin_{k}": v for k, v in asdict(self).items()}


def penetration_t(face: FaceModel, sites: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Depth (F, P) m of the sites inside the face, along its normals, and those normals
    (F, 3, P), for sites given as columns (F, 3, P): the simulation's inner loop."""
    f, _, n = sites.shape
    xz = sites[:, 0::2].transpose(1, 0, 2).reshape(2, f * n)  # rows x and z of all sites
    y, gx, gz = face.surface_xz(xz)
    inv = 1.0 / np.sqrt(1.0 + gx * gx + gz * gz)
    depth = (y - sites[:, 1].ravel()) * inv
    normals = np.stack([-gx * inv, inv, -gz * inv]).reshape(3, f, n).transpose(1, 0, 2)
    return depth.reshape(f, n), normals


def reading(
    depth: np.ndarray, site_normals: np.ndarray, face_normals: np.ndarray, skin: SkinModel, axis: int = -1
) -> np.ndarray:
    """Noise-free taxel readings 0..255 (float): ``255 (1 - exp(-c / d0))``, ``c = d max(0, -n . N)``.

    ``depth`` (...) m inside the face; ``site_normals`` n and ``face_normals`` N hold their 3
    components along ``axis`` (-1: (..., 3); 1: columns (F, 3, P) as in :func:`penetration_t`).
    A taxel pressed straight on reads its full compression; one tilted by an angle a reads
    ``cos a`` of it; one facing away reads nothing. This is the only taxel model; the face scan
    calls it at every physics step.
    """
    facing = np.clip(-(site_normals * face_normals).sum(axis), 0.0, 1.0)
    c = np.maximum(depth, 0.0) * facing
    out: npt.NDArray[np.float64] = PRESSURE_FULL_SCALE * (1.0 - np.exp(c * (-1.0 / skin.saturation_depth)))
    return out


def quantise(values: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """Readings as the sensor gives them: add ``noise`` (same shape), round, clip to 0..255."""
    out: npt.NDArray[np.float64] = np.minimum(np.maximum(np.rint(values + noise), 0.0), float(PRESSURE_FULL_SCALE))
    return out
