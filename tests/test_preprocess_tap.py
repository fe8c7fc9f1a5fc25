"""Tap preprocessing: drift compensation, pressure, the 250-sample contact window, errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tactool.errors import FeatureError
from tactool.io import read_session, write_session
from tactool.preprocess.tap import WINDOW_SAMPLES, preprocess_tap, taxel_names
from conftest import RECORDINGS
from tactool.evaluate.first_tap import crossval
from tactool.preprocess import load_features
from tactool.session import TaxelEncoding
from tap_synth import PATTERNS, make_tap_session


def first_tap_accuracy(features) -> float:
    predictions = crossval(features)
    return sum(p.predicted == p.label for p in predictions) / len(predictions)


@pytest.mark.parametrize("scenario", ["backward", "lateral"])
def test_drift_compensation_is_what_keeps_the_sample_taps_at_100_percent(scenario: str) -> None:
    """The sample taps drift by tens of units over their scenario (docs/tap-rig.md). Classified
    on 244 - raw as it is, taps whose drift resembles the other class's training tap go wrong;
    with the baseline removed, the paper's first-tap protocol is right on every tap."""
    folder = RECORDINGS / "taps" / scenario
    compensated = first_tap_accuracy(load_features([folder]))
    raw = first_tap_accuracy(load_features([folder], compensate_drift=False))
    print(f"{scenario}: compensated {compensated:.3f}, uncompensated {raw:.3f}")
    assert compensated == 1.0
    assert raw <= 0.9


def test_drift_compensation_on_a_fresh_sensor() -> None:
    """The same on a freshly simulated backward sweep with another seed (another fingertip and drift)."""
    from tactool.sim.tap import scenario_taps, simulate_tap

    seed = 1
    print(f"seed={seed}")
    sessions = [simulate_tap("backward", t.index, seed) for t in scenario_taps("backward")]
    compensated = first_tap_accuracy([preprocess_tap(s) for s in sessions])
    raw = first_tap_accuracy([preprocess_tap(s, compensate_drift=False) for s in sessions])
    assert compensated == 1.0 and raw < 0.9


def test_window_shape_names_and_meta() -> None:
    session = make_tap_session("edge", index=3, seed=1)
    fs = preprocess_tap(session)
    assert fs.values.shape == (WINDOW_SAMPLES, 12)
    assert fs.channel_names == tuple(f"t{i:02d}" for i in range(1, 13))
    assert fs.coordinate_name == "t"
    assert fs.coordinate[0] == 0.0
    np.testing.assert_allclose(np.diff(fs.coordinate), 0.02)
    assert fs.coordinate[1] == 0.02 and fs.coordinate[-1] == 4.98  # from integer ns, no float residue
    assert fs.meta.label == "edge" and fs.meta.params["x_mm"] == 3.0
    assert fs.provenance["window_start"] == 80  # the synthetic onset


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_drift_is_removed_and_pressure_grows_with_contact(seed: int) -> None:
    print(f"seed={seed}")
    session = make_tap_session("edge", seed=seed, drift=30.0, noise=0.5, ramp=0)
    fs = preprocess_tap(session)
    # Without compensation the 30-unit drift would bias the means by up to 15; with it the
    # window's mean equals the contact pattern (the ±10% amplitude jitter averages out).
    np.testing.assert_allclose(fs.values.mean(axis=0), PATTERNS["edge"], rtol=0.03, atol=0.5)
    assert np.all(fs.values > 0)


def test_baseline_is_interpolated_between_both_sides() -> None:
    """A taxel drifting by 40 units: its no-contact level after the tap is 40 below the one before."""
    session = make_tap_session("plane", seed=4, drift=40.0, noise=0.0, ramp=0)
    raw = session.taxels[:, 0, :].astype(float)
    naive = (raw[:10].mean(axis=0) - raw[80:330]).mean(axis=0)  # baseline from the first samples only
    fs = preprocess_tap(session)
    assert np.max(np.abs(naive - PATTERNS["plane"])) > 5.0
    np.testing.assert_allclose(fs.values.mean(axis=0), PATTERNS["plane"], rtol=0.03, atol=0.6)


def test_pressure_encoding_is_not_inverted() -> None:
    session = make_tap_session("plane", seed=5)
    flipped = dataclasses.replace(session, taxels=(244.0 - session.taxels).astype(np.float32),
                                  taxel_encoding=TaxelEncoding.PRESSURE_0_255)
    np.testing.assert_allclose(preprocess_tap(flipped).values, preprocess_tap(session).values, atol=1e-4)


def test_short_contact_is_centred_in_the_window() -> None:
    fs = preprocess_tap(make_tap_session("plane", seed=6, pre=100, contact=150, post=100, ramp=0))
    start, stop = fs.provenance["contact_samples"]
    assert (start, stop) == (100, 250)
    assert fs.provenance["window_start"] == 50
    assert fs.values.shape == (WINDOW_SAMPLES, 12)


def test_face_only_parameters_are_ignored_and_window_is_a_parameter() -> None:
    session = make_tap_session("plane", seed=7)
    assert preprocess_tap(session, grid=140, frac=0.1).values.shape == (250, 12)
    assert preprocess_tap(session, window=200).values.shape == (200, 12)


def test_no_contact_is_an_error_naming_the_file() -> None:
    session = make_tap_session("plane", seed=8, pattern=np.zeros(12))
    with pytest.raises(FeatureError, match=r"tap_08\.mcap: no contact found"):
        preprocess_tap(session, path="tap_08.mcap")


def test_too_short_and_non_finite_are_errors() -> None:
    session = make_tap_session("plane", seed=9, pre=20, contact=150, post=20)
    with pytest.raises(FeatureError, match="too short: 190 taxel samples"):
        preprocess_tap(session, path="x.mcap")
    session = make_tap_session("plane", seed=9)
    session.taxels[5, 0, 3] = np.nan
    with pytest.raises(FeatureError, match="1 non-finite taxel values"):
        preprocess_tap(session, path="x.mcap")


def test_several_fingers_get_prefixed_names() -> None:
    assert taxel_names(("index", "middle"), 2) == ("index.t01", "index.t02", "middle.t01", "middle.t02")


def test_from_a_real_mcap_file(tmp_path: Path) -> None:
    session = make_tap_session("edge", index=2, seed=10)
    back = read_session(write_session(tmp_path / "tap_02.mcap", session))
    np.testing.assert_array_equal(preprocess_tap(back).values, preprocess_tap(session).values)


def test_the_shared_dispatcher_picks_the_tap_steps(tmp_path: Path) -> None:
    from tactool.preprocess import load_one, preprocess_session

    session = make_tap_session("plane", index=1, seed=11)
    fs = preprocess_session(session, path="taps/tap_01.mcap", grid=140, frac=None, window=None)
    assert fs.values.shape == (250, 12) and fs.provenance["source_file"] == "taps/tap_01.mcap"
    flat = make_tap_session("plane", seed=12, pattern=np.zeros(12))
    with pytest.raises(FeatureError, match=r"^taps/tap_02\.mcap: no contact found"):
        preprocess_session(flat, path="taps/tap_02.mcap")
    path = write_session(tmp_path / "tap_01.mcap", session)
    np.testing.assert_array_equal(load_one(path).values, fs.values)
