"""Face-scan features: the face paper's pre-processing (Sommer & Billard, Sec. III-A).

From the raw angles θ_f^t of the two following fingers (index f=1, middle f=2) to the slopes
d x̃_f^g / dz on a regular grid of the hand's vertical coordinate z:

1. ``x = sin(θ)`` per finger (Eq. 2), which is linear in the hand–face distance.
   θ is the angle of each finger's **proximal** joint (``*_index_proximal*``,
   ``*_medium_proximal*`` / ``*_middle_proximal*``): the paper follows the face with one joint
   per finger. On the iCub (and in tactool's simulated hand) the distal joint is coupled to the
   proximal one by the tendon, so it carries no independent information; it is not used, and
   its recorded angle only enters through that coupling, i.e. not at all in the features.
2. The hand's z (metres, from ``/hand/pose``) is interpolated onto the joint timestamps, and x
   is resampled onto G+1 points spaced regularly along z (``grid`` = G, default 140, footnote 3),
   so that the hand's varying speed does not matter.
3. ``d x̃ / dz`` by the backward finite difference of Eq. (3): G values per finger.
4. De-noised with lowess (statsmodels; local linear regression, i.e. degree 1) with span
   ``frac``. Plain lowess by default (``it=0``: one weighted least-squares fit per point, the
   paper's "local regression using weighted linear least squares and a 1st degree polynomial
   model"); ``lowess_robust=True`` (``preprocess --lowess-robust``) adds statsmodels' three
   robustifying iterations (``it=3``), which down-weight outlying points and so change the
   smoothed slopes where the face has sharp features. Default 0.05: each local fit uses 5% of
   the G points (7 of 140, about 1 cm of a 20 cm face). Eq. (3) divides sensor noise by Δz,
   so some smoothing is needed, but the facial features the HMM must see (the nose bump, the
   eye sockets: 2–4 cm) span 10–30 grid points and must survive; 0.05 keeps them while
   removing sample-to-sample noise. The paper does not give its value.

All functions are pure numpy: arrays in, arrays out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from tactool.errors import FeatureError
from tactool.session import FeatureSet, Session

#: G, the number of grid points along z (face paper, footnote 3).
DEFAULT_GRID = 140
#: lowess span, fraction of the G points in each local fit (see the module docstring).
DEFAULT_FRAC = 0.05
#: Fewest joint samples for a usable scan (the paper's scans have ~400 at 50 Hz).
MIN_SAMPLES = 20
#: Least vertical travel of the hand for resampling, metres (a face is 10–30 cm high).
MIN_Z_TRAVEL_M = 0.01

#: Channel name → substrings that identify its joint, tried in order.
FINGER_JOINTS: dict[str, tuple[tuple[str, ...], ...]] = {
    "index": (("index", "proximal"), ("index",)),
    "middle": (("medium", "proximal"), ("middle", "proximal"), ("medium",), ("middle",)),
}


@dataclass(frozen=True)
class FaceParams:
    """Preprocessing parameters: ``grid`` G (points), ``frac`` lowess span (fraction of G),
    ``lowess_robust`` (statsmodels' robust lowess, it=3, instead of the paper's plain one)."""

    grid: int = DEFAULT_GRID
    frac: float = DEFAULT_FRAC
    lowess_robust: bool = False

    def __post_init__(self) -> None:
        if int(self.grid) < 10:
            raise FeatureError(f"--grid must be at least 10 points, got {self.grid}")
        if not 0 < float(self.frac) <= 1:
            raise FeatureError(f"--frac must be in (0, 1], got {self.frac}")

    def as_dict(self) -> dict[str, Any]:
        return {"grid": int(self.grid), "frac": float(self.frac), "lowess_robust": bool(self.lowess_robust)}


def finger_joint_indices(joint_names: tuple[str, ...] | list[str]) -> dict[str, int]:
    """Column of each finger's proximal joint in ``joint_position``; FeatureError if missing."""
    lowered = [n.lower() for n in joint_names]
    out: dict[str, int] = {}
    for finger, patterns in FINGER_JOINTS.items():
        for pattern in patterns:
            hits = [i for i, n in enumerate(lowered) if all(p in n for p in pattern) and "distal" not in n]
            if hits:
                out[finger] = hits[0]
                break
        else:
            raise FeatureError(f"no {finger} finger joint among the recorded joints {list(joint_names)}")
    return out


def linearise(theta: np.ndarray) -> np.ndarray:
    """Eq. (2) of the face paper: x = sin(θ). ``theta`` (T, F) rad → (T, F)."""
    x: npt.NDArray[np.float64] = np.sin(theta)
    return x


def monotone_along_z(z: np.ndarray) -> np.ndarray:
    """Indices of the samples where the hand reaches new ground along its direction of travel.

    ``z`` (T,) metres. The hand moves one way (top to bottom); pauses and small back-steps
    from controller noise would make z non-monotonic, which interpolation cannot take. Keeping
    only the samples that go strictly further leaves a strictly monotonic z. Returns (T',) ints.
    """
    direction = 1.0 if z[-1] >= z[0] else -1.0
    travelled = direction * (z - z[0])
    best = np.maximum.accumulate(travelled)
    keep = np.ones(len(z), dtype=bool)
    keep[1:] = travelled[1:] > best[:-1]
    return np.flatnonzero(keep)


def resample_on_z(z: np.ndarray, x: np.ndarray, G: int) -> tuple[np.ndarray, np.ndarray]:
    """Resample x onto G+1 points spaced regularly from z's first to last value (Sec. III-A).

    ``z`` (T,) metres, ``x`` (T, F). Returns ``z_grid`` (G+1,) and ``x_tilde`` (G+1, F).
    """
    keep = monotone_along_z(z)
    zk, xk = z[keep], x[keep]
    z_grid = np.linspace(zk[0], zk[-1], G + 1)
    order = np.argsort(zk)  # np.interp needs increasing sample points
    x_tilde = np.column_stack([np.interp(z_grid, zk[order], xk[order, f]) for f in range(x.shape[1])])
    return z_grid, x_tilde


def slope(z_grid: np.ndarray, x_tilde: np.ndarray) -> np.ndarray:
    """Eq. (3) of the face paper: (x̃^g − x̃^{g−1}) / Δz for g = 1..G. (G+1, F) → (G, F), per metre."""
    dz = z_grid[1] - z_grid[0]  # signed: negative when the hand moves down
    dx_dz: npt.NDArray[np.float64] = np.diff(x_tilde, axis=0) / dz
    return dx_dz


def lowess_smooth(z: np.ndarray, y: np.ndarray, frac: float, robust: bool = False) -> np.ndarray:
    """Lowess of each column of ``y`` (G, F) against ``z`` (G,): local linear fits, span ``frac``;
    plain (it=0) unless ``robust`` (it=3)."""
    from statsmodels.nonparametric.smoothers_lowess import lowess

    it = 3 if robust else 0
    # delta=0: the grid is small, so every point gets its own local fit.
    return np.column_stack(
        [lowess(y[:, f], z, frac=frac, it=it, delta=0.0, return_sorted=False) for f in range(y.shape[1])]
    )


def face_features_from_arrays(
    joint_t: np.ndarray, theta: np.ndarray, pose_t: np.ndarray, pose_z: np.ndarray, params: FaceParams
) -> tuple[np.ndarray, np.ndarray]:
    """The whole Sec. III-A chain on arrays.

    ``joint_t`` (T,) ns, ``theta`` (T, F) rad, ``pose_t`` (K,) ns, ``pose_z`` (K,) metres.
    Returns ``z`` (G,) metres (the upper end of each difference of Eq. 3) and ``values`` (G, F),
    the smoothed slopes d x̃ / dz per metre. Raises FeatureError (without a file; the caller adds it).
    """
    if len(joint_t) < MIN_SAMPLES:
        raise FeatureError(f"too short: {len(joint_t)} joint samples, need at least {MIN_SAMPLES}")
    if len(pose_t) < 2:
        raise FeatureError(f"too short: {len(pose_t)} /hand/pose samples, need at least 2")
    for name, a in (
        ("joint angles", theta),
        ("hand z", pose_z),
        ("joint timestamps", joint_t),
        ("pose timestamps", pose_t),
    ):
        if not np.all(np.isfinite(a)):
            bad = int(np.count_nonzero(~np.isfinite(a)))
            raise FeatureError(f"{bad} NaN or inf values in the {name}")
    order = np.argsort(pose_t, kind="stable")
    t0 = min(int(joint_t[0]), int(pose_t[0]))
    # z of the hand at each joint sample (relative times keep float64 precise)
    z = np.interp((joint_t - t0).astype(np.float64), (pose_t[order] - t0).astype(np.float64), pose_z[order])
    travel = float(np.ptp(z))
    if travel < MIN_Z_TRAVEL_M:
        raise FeatureError(
            f"hand z moved only {travel * 1000:.2f} mm (from {z[0]:.4f} to {z[-1]:.4f} m); "
            f"need at least {MIN_Z_TRAVEL_M * 1000:.0f} mm to resample onto {params.grid} points"
        )
    if len(monotone_along_z(z)) < MIN_SAMPLES // 2:  # checked before resampling relies on it
        raise FeatureError("too short: the hand advances along z in too few samples to resample")
    x = linearise(theta)  # Eq. (2)
    z_grid, x_tilde = resample_on_z(z, x, int(params.grid))
    d = slope(z_grid, x_tilde)  # Eq. (3)
    values = lowess_smooth(z_grid[1:], d, float(params.frac), bool(params.lowess_robust))
    if not np.all(np.isfinite(values)):
        raise FeatureError("preprocessing produced NaN values (lowess span too small for this grid?)")
    return z_grid[1:], values


def preprocess_face(
    session: Session, *, grid: int = DEFAULT_GRID, frac: float = DEFAULT_FRAC, lowess_robust: bool = False
) -> FeatureSet:
    """A face-scan :class:`Session` → :class:`FeatureSet` of slopes (G, 2), channels (index, middle).

    Raises FeatureError for missing topics, too few samples, non-finite values, or a hand that
    does not move along z. The caller adds the file name to the error.
    """
    params = FaceParams(grid=grid, frac=frac, lowess_robust=bool(lowess_robust))
    missing = [
        topic
        for topic, n in (("/hand/joint_states", len(session.joint_t)), ("/hand/pose", len(session.pose_t)))
        if n == 0
    ]
    if missing:
        raise FeatureError(
            f"missing topic{'s' if len(missing) > 1 else ''} {', '.join(missing)} (a face scan needs both)"
        )
    cols = finger_joint_indices(session.joint_names)
    theta = session.joint_position[:, [cols["index"], cols["middle"]]]  # (T, 2) rad
    z, values = face_features_from_arrays(session.joint_t, theta, session.pose_t, session.position[:, 2], params)
    return FeatureSet(
        meta=session.meta,
        coordinate_name="z",
        coordinate=z,
        channel_names=("index", "middle"),
        values=values,
        provenance={
            "preprocess": "face",
            "params": params.as_dict(),
            "joints": {f: session.joint_names[i] for f, i in cols.items()},
            "t0_ns": int(session.joint_t[0]),
        },
    )
