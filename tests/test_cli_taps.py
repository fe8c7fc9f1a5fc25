"""The tap experiment through the real CLI on the sample recordings (recordings/taps/)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import RECORDINGS
from tactool.cli import cli
from tactool.models.persist import load_model

TAPS = RECORDINGS / "taps"
#: Taps per scenario and per class (tap paper, Sec. 2B): backward 10 + 10, lateral 6 + 6.
TAPS_PER_CLASS = {"backward": 10, "lateral": 6}


def run(*args: str) -> str:
    result = CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return result.output


@pytest.mark.parametrize("scenario", ["backward", "lateral"])
def test_crossval_first_tap_is_100_percent_as_in_the_paper(scenario: str) -> None:
    doc = json.loads(run("crossval", "--classifier", "histogram", TAPS / scenario, "--json"))
    assert doc["classifier"] == "histogram" and doc["protocol"] == "first-tap" and doc["runs"] == 1
    n = TAPS_PER_CLASS[scenario] - 1  # the first tap of each class trains, the rest test
    assert doc["confusion"] == {"labels": ["edge", "plane"], "counts": [[n, 0], [0, n]]}
    assert doc["accuracy"] == 1.0
    assert {lab: v["accuracy"] for lab, v in doc["per_label"].items()} == {"edge": 1.0, "plane": 1.0}
    assert all("x_mm" in t for t in doc["trajectories"])


@pytest.mark.parametrize("scenario", ["backward", "lateral"])
def test_crossval_leave_one_out(scenario: str) -> None:
    doc = json.loads(run("crossval", TAPS / scenario, "--protocol", "leave-one-out", "--json"))
    assert doc["protocol"] == "leave-one-out"
    assert sum(map(sum, doc["confusion"]["counts"])) == 2 * TAPS_PER_CLASS[scenario]
    assert doc["accuracy"] == 1.0


def test_crossval_report_shows_tables_1_2_and_fig_5() -> None:
    out = run("crossval", "--classifier", "histogram", TAPS / "backward")
    assert "accuracy 100.0% over 18 test taps" in out
    lines = [line.split() for line in out.splitlines()]
    assert ["edge", "100%", "0%", "9"] in lines and ["plane", "0%", "100%", "9"] in lines
    assert ["0", "0", "plane", "(train)"] in lines  # tap 0 at x = 0 mm trains the plane class
    assert ["19", "19", "edge", "edge", "yes"] in lines


def test_threshold_sweep_in_crossval() -> None:
    doc = json.loads(run("crossval", TAPS / "lateral", "--threshold", "0.5,0.999999999999", "--json"))
    sweep = doc["threshold_sweep"]
    assert [r["threshold"] for r in sweep] == [0.5, 0.999999999999]
    assert sweep[0]["mean_samples"] <= sweep[1]["mean_samples"] < 250
    assert sweep[1]["accuracy"] == 1.0  # sure enough: as right as reading the whole tap, far sooner


def test_train_classify_with_threshold(tmp_path: Path) -> None:
    model = tmp_path / "taps.model.json"
    run("train", TAPS / "backward" / "tap_00.mcap", TAPS / "backward" / "tap_10.mcap", "--out", model, "--bins", "20")
    clf, doc = load_model(model)
    assert doc["kind"] == "histogram" and clf.get_params()["bins"] == 20
    results = json.loads(run("classify", "--model", model, TAPS / "backward", "--json"))
    assert len(results) == 20 and all(r["predicted"] == r["label"] for r in results)
    sure = json.loads(run("classify", "--model", model, TAPS / "backward", "--threshold", "0.999999999999", "--json"))
    assert all(1 <= r["samples_used"] < 250 for r in sure)
    assert all(r["predicted"] == r["label"] for r in sure)


def test_preprocess_then_crossval_gives_the_same_result(tmp_path: Path) -> None:
    run("preprocess", TAPS / "lateral", "--out", tmp_path / "features")
    files = sorted((tmp_path / "features").rglob("*.mcap"))
    assert len(files) == 12
    raw = json.loads(run("crossval", TAPS / "lateral", "--json"))
    pre = json.loads(run("crossval", tmp_path / "features", "--json"))
    assert pre["confusion"] == raw["confusion"] and pre["accuracy"] == raw["accuracy"] == 1.0


def test_the_across_scenario_runs_through_crossval() -> None:
    """recordings/taps/across steps the pad across the edge (for localisation, docs/results-taps.md);
    the paper's protocol runs on it too and each tap reports where the pad was."""
    doc = json.loads(run("crossval", TAPS / "across", "--json"))
    assert sum(map(sum, doc["confusion"]["counts"])) == 9  # 11 taps, the first plane (+5) and edge (0) train
    assert {t["inside_mm"] for t in doc["trajectories"]} == {4.0, 3.0, 2.0, 1.0, -1.0, -2.0, -3.0, -4.0, -5.0}
