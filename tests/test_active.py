"""Decide when sure: posteriors accumulated sample by sample, and the speed-accuracy sweep."""

from __future__ import annotations

import numpy as np
import pytest

from tactool.errors import InputError, ModelError
from tactool.evaluate.active import classify_until_sure, posterior_path, threshold_sweep
from tactool.models.histogram import HistogramClassifier
from tactool.preprocess.tap import preprocess_tap
from tap_synth import make_tap_session

SEED = 7


def _two_class_model() -> HistogramClassifier:
    """Taxel values 0 or 1; class "a" gives 0 probability 3/4 (smoothed), class "b" gives 1 probability 3/4."""
    a = np.array([[0.0]] * 5 + [[1.0]])
    b = np.array([[1.0]] * 5 + [[0.0]])
    return HistogramClassifier(bins=2, alpha=1.0).fit([a, b], ["a", "b"])


def test_posterior_grows_while_the_evidence_agrees() -> None:
    model = _two_class_model()
    labels, post = posterior_path(model, np.zeros((12, 1)))  # every sample favours "a"
    assert labels == ["a", "b"]
    np.testing.assert_allclose(post.sum(axis=1), 1.0)
    assert np.all(np.diff(post[:, 0]) > 0)
    # Each sample multiplies the odds by (6/8) / (2/8) = 3: after t samples P(a) = 3^t / (3^t + 1).
    np.testing.assert_allclose(post[:, 0], [3.0**t / (3.0**t + 1) for t in range(1, 13)])
    _, post = posterior_path(model, np.array([[0.0], [1.0], [0.0], [1.0]]))  # evidence cancels out
    np.testing.assert_allclose(post[:, 0], [0.75, 0.5, 0.75, 0.5])


def test_stops_at_the_first_sample_past_the_threshold() -> None:
    model = _two_class_model()
    x = np.zeros((12, 1))
    # P(a) after t samples: 0.75, 0.9, 0.964, 0.988, 0.9959, ...
    assert classify_until_sure(model, x, 0.5)[2] == 1
    assert classify_until_sure(model, x, 0.95)[2] == 3
    predicted, posterior, used = classify_until_sure(model, x, 0.99)
    assert (predicted, used) == ("a", 5)
    assert posterior["a"] == pytest.approx(243 / 244)
    # Never sure enough: all 12 samples are read, the decision is still the argmax.
    predicted, posterior, used = classify_until_sure(model, x, 0.9999999)
    assert (predicted, used) == ("a", 12)
    assert sum(posterior.values()) == pytest.approx(1.0)


def _taps(seed: int) -> list:
    print(f"seed={seed}")
    sessions = [
        make_tap_session(label, index=i, seed=seed + i, ramp=0) for i, label in enumerate(["plane"] * 4 + ["edge"] * 4)
    ]
    return [preprocess_tap(s) for s in sessions]


@pytest.mark.parametrize("seed", [SEED, 8, 9])
def test_samples_used_grows_with_the_threshold_and_easy_taps_stop_early(seed: int) -> None:
    taps = _taps(seed)
    model = HistogramClassifier(bins=20).fit([taps[0].values, taps[4].values], ["plane", "edge"])
    for fs in taps[1:4] + taps[5:]:
        used = [classify_until_sure(model, fs, th)[2] for th in (0.6, 0.9, 0.99, 0.999999)]
        assert used == sorted(used)
        predicted, _, n = classify_until_sure(model, fs, 0.99)
        assert predicted == fs.label
        assert n < 20  # taxels 2 and 10 press twice as hard on the edge: a few samples suffice


@pytest.mark.parametrize("seed", [SEED, 8, 9])
def test_threshold_sweep_is_the_speed_accuracy_trade_off(seed: int) -> None:
    rows = threshold_sweep(_taps(seed), [0.5, 0.9, 0.99, 0.999], bins=20, seed=0)
    assert [r["threshold"] for r in rows] == [0.5, 0.9, 0.99, 0.999]
    assert all(r["taps"] == 6 for r in rows)
    means = [r["mean_samples"] for r in rows]
    assert means == sorted(means) and means[0] >= 1
    assert rows[-1]["accuracy"] == 1.0
    assert rows[-1]["mean_time_s"] == pytest.approx(0.02 * rows[-1]["mean_samples"])
    loo = threshold_sweep(_taps(seed), [0.99], bins=20, seed=0, protocol="leave-one-out")
    assert loo[0]["taps"] == 8


def test_bad_threshold_and_models_that_cannot_accumulate() -> None:
    with pytest.raises(InputError, match="threshold"):
        classify_until_sure(_two_class_model(), np.zeros((3, 1)), 1.5)

    class NoAccumulation:
        pass

    with pytest.raises(ModelError, match="cannot accumulate"):
        classify_until_sure(NoAccumulation(), np.zeros((3, 1)), 0.9)


def test_sweep_table_prints_thresholds_in_full() -> None:
    from tactool.evaluate.render import format_threshold_sweep

    rows = threshold_sweep(_taps(SEED), [0.9, 0.999999], bins=20, seed=0)
    text = format_threshold_sweep(rows)
    assert "0.999999 " in text and "\n1 " not in text
