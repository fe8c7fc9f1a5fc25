"""The iCub fingertip sensor: its taxel layout, the raw range of each encoding, raw to pressure.

One source for these facts, shared by the simulators (``sim``), the devices, preprocessing
and the viewer. The layout comes from ``tactool/data/fingertip.json``; the encodings are
:class:`~tactool.session.TaxelEncoding` (how a file says which sensor it holds):

- ``pressure-0-255`` (face paper): 0 is no contact, 255 full scale, growing with pressure.
- ``capacitive-0-244`` (tap paper, Sec. 2A): :data:`CAPACITIVE_NO_CONTACT` (244) is no
  contact, 0 the most pressure; the reading falls as the dielectric is squeezed.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactool.session import TaxelEncoding

DATA = Path(__file__).with_name("data")

#: Raw value of a pressure taxel at full scale (``pressure-0-255``); 0 is no contact.
PRESSURE_FULL_SCALE: int = 255
#: Raw value of a capacitive taxel without contact (``capacitive-0-244``, tap paper Sec. 2A); 0
#: is the most pressure.
CAPACITIVE_NO_CONTACT: int = 244

#: Each encoding's raw range, ``(lowest, highest)`` raw units.
RAW_RANGE: dict[TaxelEncoding, tuple[int, int]] = {
    TaxelEncoding.PRESSURE_0_255: (0, PRESSURE_FULL_SCALE),
    TaxelEncoding.CAPACITIVE_0_244: (0, CAPACITIVE_NO_CONTACT),
}


def full_scale(encoding: TaxelEncoding) -> float:
    """The largest pressure :func:`to_pressure` gives for ``encoding`` (raw units)."""
    low, high = RAW_RANGE[encoding]
    return float(high - low)


def to_pressure(raw: np.ndarray, encoding: TaxelEncoding) -> np.ndarray:
    """Raw taxel values (any shape) to float64 pressure in raw units: 0 is no contact, higher is
    more pressure. ``capacitive-0-244`` becomes ``244 - raw``; ``pressure-0-255`` is pressure
    already (a copy is returned)."""
    values = np.asarray(raw, dtype=np.float64)
    if encoding is TaxelEncoding.CAPACITIVE_0_244:
        return CAPACITIVE_NO_CONTACT - values
    return values.copy()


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
    """The iCub fingertip's 12 taxels, from ``tactool/data/fingertip.json``."""
    doc = json.loads((DATA / "fingertip.json").read_text())
    positions = np.array([t["position_m"] for t in doc["taxels"]], dtype=np.float64)
    normals = np.array([t["normal"] for t in doc["taxels"]], dtype=np.float64)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return TaxelLayout(positions, normals, float(doc["radius_m"]))
