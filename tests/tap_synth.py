"""Synthetic tap sessions for the tap tests: known contact, known drift, known class patterns."""

from __future__ import annotations

import numpy as np

from conftest import sim_stamps
from tactool.session import Experiment, Session, SessionMeta, Source, TaxelEncoding

#: Mean contact pressure (raw units below the no-contact level) of each taxel, per class:
#: the edge presses taxels 2 and 10 harder, as in the tap paper's Fig. 4.
PATTERNS = {
    "plane": np.array([20, 30, 30, 20, 25, 35, 35, 25, 20, 30, 30, 20], dtype=float),
    "edge": np.array([20, 60, 30, 20, 25, 35, 35, 25, 20, 60, 30, 20], dtype=float),
}


def make_tap_session(
    label: str = "plane",
    index: int = 0,
    seed: int = 0,
    *,
    pre: int = 80,
    contact: int = 250,
    post: int = 80,
    drift: float = 10.0,
    noise: float = 1.0,
    ramp: int = 5,
    pattern: np.ndarray | None = None,
    offset: float = 0.0,
) -> Session:
    """One tap at 50 Hz: ``pre`` no-contact samples, ``contact`` samples, ``post`` no-contact.

    Each taxel's no-contact level starts ``offset`` units below 244 (a tap late in a drifting
    session) and drifts linearly down by up to ``drift`` raw units over the session (so it never
    saturates at 244); the contact lowers the raw value by the
    class ``pattern`` with ``ramp``-sample rises and falls; Gaussian noise of std ``noise``.
    """
    rng = np.random.default_rng(seed)
    m = pre + contact + post
    t = sim_stamps(m)
    level = 244.0 - offset - np.linspace(0.0, 1.0, m)[:, None] * rng.uniform(0.2, 1.0, 12) * drift  # (M, 12)
    profile = np.zeros(m)
    profile[pre : pre + contact] = 1.0
    if ramp:
        profile[pre : pre + ramp] = np.linspace(1 / ramp, 1.0, ramp)
        profile[pre + contact - ramp : pre + contact] = np.linspace(1.0, 1 / ramp, ramp)
    amp = PATTERNS[label] if pattern is None else pattern
    raw = level - profile[:, None] * amp * rng.uniform(0.9, 1.1, (m, 1)) + rng.normal(0.0, noise, (m, 12))
    raw = np.clip(np.round(raw), 0, 244)
    return Session(
        meta=SessionMeta(
            label, Experiment.TAP, index, Source.SIM, seed, {"x_mm": float(index), "scenario": "synthetic"}
        ),
        finger_names=("index",),
        taxel_encoding=TaxelEncoding.CAPACITIVE_0_244,
        taxel_t=t,
        taxels=raw.astype(np.float32)[:, None, :],
    )
