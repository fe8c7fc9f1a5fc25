"""The iCub fingertip's taxel layout, from ``tactool/data/fingertip.json``.

A fact about the sensor, shared by the simulations, devices and the viewer.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA = Path(__file__).with_name("data")


@dataclass(frozen=True)
class TaxelLayout:
    """Taxel centres ``positions`` (P, 3) in metres and outward unit ``normals`` (P, 3), in the
    fingertip frame: origin at the pad centre on the surface, x towards the tip, z the pad's
    outward normal. ``radius`` is the fingertip's radius of curvature in metres."""

    positions: np.ndarray
    normals: np.ndarray
    radius: float

    @property
    def count(self) -> int:
        return len(self.positions)


@functools.cache
def fingertip_layout() -> TaxelLayout:
    doc = json.loads((DATA / "fingertip.json").read_text())
    positions = np.array([t["position_m"] for t in doc["taxels"]], dtype=np.float64)
    normals = np.array([t["normal"] for t in doc["taxels"]], dtype=np.float64)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return TaxelLayout(positions, normals, float(doc["radius_m"]))
