"""Synthetic face-scan data with a known answer, for the face-side tests.

* :func:`hmm_features`: feature sequences sampled (hmmlearn's ``sample``) from known,
  well-separated GMM-HMMs, one per label, as FeatureSets like ``tactool preprocess`` makes.
* :func:`raw_scan`: a raw face-scan Session whose finger angles follow a known profile along z.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from conftest import HAND_JOINTS, sim_stamps
from tactool.io import write_features
from tactool.session import SIM_EPOCH_NS, Experiment, FeatureSet, Session, SessionMeta, Source

#: Per label, the means of its 3 left-to-right states over the 2 channels: well apart.
SYNTH_MEANS = {
    "A": [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]],
    "B": [[-3.0, -3.0], [-3.0, 0.0], [0.0, -3.0]],
    "C": [[3.0, 3.0], [3.0, -3.0], [-3.0, 3.0]],
}


def known_hmm(label: str, seed: int = 0):  # -> hmmlearn GMMHMM
    from hmmlearn.hmm import GMMHMM

    m = GMMHMM(n_components=3, n_mix=1, covariance_type="full", random_state=seed)
    m.n_features = 2
    m.startprob_ = np.array([1.0, 0.0, 0.0])
    m.transmat_ = np.array([[0.95, 0.05, 0.0], [0.0, 0.95, 0.05], [0.0, 0.0, 1.0]])
    m.weights_ = np.ones((3, 1))
    m.means_ = np.asarray(SYNTH_MEANS[label], dtype=float)[:, None, :]
    m.covars_ = np.tile(np.eye(2) * 0.2, (3, 1, 1, 1))
    return m


def hmm_features(labels: tuple[str, ...] = ("A", "B", "C"), n: int = 5, T: int = 60, seed: int = 0) -> list[FeatureSet]:
    """``n`` sequences (T, 2) per label sampled from its known GMM-HMM."""
    print(f"hmm_features seed={seed}")
    out = []
    for li, label in enumerate(labels):
        model = known_hmm(label)
        for i in range(n):
            X, _ = model.sample(T, random_state=seed * 1000 + li * 100 + i)
            z = np.linspace(0.30, 0.10, T)
            meta = SessionMeta(label=label, experiment=Experiment.FACE_SCAN, index=i, source=Source.SIM, seed=seed)
            out.append(
                FeatureSet(
                    meta,
                    "z",
                    z,
                    ("index", "middle"),
                    X,
                    {"preprocess": "synthetic", "params": {"grid": T}, "t0_ns": SIM_EPOCH_NS},
                )
            )
    return out


def write_hmm_features(folder: Path, **kw) -> list[Path]:
    """:func:`hmm_features` written through the real MCAP writer: folder/<label>/<label>_NN.mcap."""
    paths = []
    for fs in hmm_features(**kw):
        paths.append(write_features(folder / fs.label / f"{fs.label}_{fs.meta.index:02d}.mcap", fs))
    return paths


def profile(z: np.ndarray, label: str, finger: int) -> np.ndarray:
    """A face profile: hand–face distance factor along z per label (no units; sin θ)."""
    k = {"A": 30.0, "B": 55.0, "C": 80.0}[label]
    return 0.5 + 0.25 * np.sin(k * z + finger)


def raw_scan(
    label: str = "A", index: int = 0, seed: int = 0, T: int = 400, travel: float = 0.2, noise: float = 0.002
) -> Session:
    """A raw face scan at 50 Hz: z from 0.30 m down by ``travel`` at a non-constant speed,
    index/middle proximal angles θ = asin(profile), distal coupled (equal), small angle noise."""
    rng = np.random.default_rng(seed)
    t = sim_stamps(T)
    s = np.linspace(0, 1, T)
    z = 0.30 - travel * (s + 0.1 * np.sin(2 * np.pi * s) / (2 * np.pi))  # speed varies, still monotonic
    offset = 0.01 * index
    theta = np.column_stack([np.arcsin(profile(z + offset, label, f)) for f in (0, 1)])
    theta = theta + rng.normal(0, noise, theta.shape)
    joints = np.column_stack([theta[:, 0], theta[:, 0], theta[:, 1], theta[:, 1]])
    return Session(
        meta=SessionMeta(label, Experiment.FACE_SCAN, index, Source.SIM, seed, {"offset_m": offset}),
        joint_names=HAND_JOINTS,
        joint_t=t,
        joint_position=joints,
        pose_t=t,
        position=np.column_stack([np.zeros(T), np.full(T, 0.05), z]),
        orientation=np.tile([0.0, 0.0, 0.0, 1.0], (T, 1)),
    )
