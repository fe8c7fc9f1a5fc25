"""tactool.sensor: the one place for the fingertip's facts (layout, raw ranges, raw to pressure)."""

from __future__ import annotations

import numpy as np

from tactool import sensor
from tactool.session import TaxelEncoding


def test_raw_to_pressure_for_each_encoding():
    raw = np.array([[244, 200, 0]], dtype=np.float32)  # as read from a file
    cap = sensor.to_pressure(raw, TaxelEncoding.CAPACITIVE_0_244)
    assert cap.dtype == np.float64 and cap.tolist() == [[0.0, 44.0, 244.0]]  # 244 = no contact
    pressure = sensor.to_pressure(raw, TaxelEncoding.PRESSURE_0_255)
    assert pressure.tolist() == [[244.0, 200.0, 0.0]]
    pressure[0, 0] = -1.0  # a copy: the caller's array is never changed
    assert raw[0, 0] == 244


def test_ranges_and_full_scale_agree_with_the_encodings_names():
    for encoding in TaxelEncoding:
        low, high = sensor.RAW_RANGE[encoding]
        assert encoding.value.endswith(f"-{low}-{high}")
        assert sensor.full_scale(encoding) == high - low
    no_contact = np.full(3, sensor.CAPACITIVE_NO_CONTACT)
    assert not sensor.to_pressure(no_contact, TaxelEncoding.CAPACITIVE_0_244).any()


def test_fingertip_layout():
    layout = sensor.fingertip_layout()
    assert layout.count == 12 and layout.positions.shape == layout.normals.shape == (12, 3)
    assert np.allclose(np.linalg.norm(layout.normals, axis=1), 1.0)
    assert 0.001 < layout.radius < 0.02 and np.abs(layout.positions).max() < 0.02  # metres, a fingertip's size
