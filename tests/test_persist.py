"""Safe model files: JSON, versioned, validated on load, for both classifier kinds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from face_synth import hmm_features
from tactool.errors import ModelError, OutputError
from tactool.models.hmm import GMMHMMClassifier
from tactool.models.persist import FORMAT_VERSION, classifier_class, load_model, make_classifier, save_model

SEED = 0


@pytest.fixture(scope="module")
def fitted() -> GMMHMMClassifier:
    print(f"seed={SEED}")
    fs = hmm_features(labels=("A", "B"), n=3, T=40, seed=SEED)
    return GMMHMMClassifier(n_states=2, n_mix=2, n_iter=20, random_state=SEED).fit(
        [f.values for f in fs], [f.label for f in fs]
    )


def test_round_trip_gives_the_same_likelihoods(fitted, tmp_path) -> None:
    path = save_model(tmp_path / "m.json", fitted, features={"channels": ["index", "middle"]})
    doc = json.loads(path.read_text())
    assert doc["format"] == "tactool-model" and doc["format_version"] == FORMAT_VERSION and doc["kind"] == "hmm"
    loaded, doc2 = load_model(path)
    X = np.random.default_rng(SEED).normal(size=(30, 2))
    assert loaded.loglik_by_label(X) == fitted.loglik_by_label(X)
    assert loaded.get_params() == fitted.get_params()
    assert doc2["features"]["channels"] == ["index", "middle"]
    with pytest.raises(OutputError, match="exists already"):
        save_model(path, fitted)


def _tampered(tmp_path, fitted, edit) -> str:
    path = save_model(tmp_path / "m.json", fitted, force=True)
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    return str(path)


def _set(label_key: str, value):
    def edit(doc):
        doc["models"]["A"][label_key] = value

    return edit


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_set("transmat", [[0.5, 0.4], [0.5, 0.5]]), "transmat row 0 sums to 0.9"),
        (_set("startprob", [0.5, 0.5, 0.0]), r"startprob has shape \(3,\)"),
        (_set("covars", [[[[1, 0], [0, -1]]] * 2] * 2), "not positive-definite"),
        (_set("means", [[[1e400, 0]] * 2] * 2), "Infinity is not allowed"),
        (_set("weights", "x"), "not numeric"),
        (lambda d: d.update(format_version=99), "format_version 99 is not supported"),
        (lambda d: d.update(kind="pickle"), "unknown classifier kind 'pickle'"),
        (lambda d: d.update(labels=["A", "B", "C"]), "do not match"),
        (lambda d: d["params"].update(n_states=3), "model has 2 states, its parameters say 3"),
    ],
)
def test_invalid_files_are_refused_naming_the_file(fitted, tmp_path, edit, message) -> None:
    path = _tampered(tmp_path, fitted, edit)
    with pytest.raises(ModelError, match=message) as info:
        load_model(path)
    assert str(info.value).startswith(path)


def test_non_json_and_nan_are_refused(tmp_path) -> None:
    bad = tmp_path / "m.pkl"
    bad.write_bytes(b"\x80\x04\x95 pickle")
    with pytest.raises(ModelError, match="not valid JSON"):
        load_model(bad)
    nan = tmp_path / "nan.json"
    nan.write_text('{"format": "tactool-model", "x": NaN}')
    with pytest.raises(ModelError, match="NaN is not allowed"):
        load_model(nan)
    with pytest.raises(ModelError, match="no such model file"):
        load_model(tmp_path / "missing.json")


def test_registry_serves_both_classifiers(tmp_path) -> None:
    assert classifier_class("hmm") is GMMHMMClassifier
    with pytest.raises(ModelError, match="takes no parameter 'n_states'"):
        make_classifier("histogram", bins=8, n_states=7)  # a typo or another kind's parameter is not dropped
    hist = make_classifier("histogram", bins=8)
    assert hist.kind == "histogram" and hist.bins == 8
    rng = np.random.default_rng(SEED)
    hist.fit([rng.normal(0, 1, (50, 3)), rng.normal(3, 1, (50, 3))], ["plane", "edge"])
    loaded, _ = load_model(save_model(tmp_path / "h.json", hist))
    x = rng.normal(3, 1, (20, 3))
    assert loaded.loglik_by_label(x) == hist.loglik_by_label(x) and loaded.predict([x])[0] == "edge"


# -- the checksum: an edit that stays valid is still caught ---------------------------------------
def _edit_mean(doc) -> None:
    doc["models"]["A"]["means"][0][0][0] += 0.125


def test_an_edit_that_stays_valid_is_edited_or_corrupted(fitted, tmp_path) -> None:
    path = _tampered(tmp_path, fitted, _edit_mean)
    with pytest.raises(ModelError, match="edited or corrupted") as info:
        load_model(path)
    assert str(info.value).startswith(path) and "--trust-edited" in str(info.value)
    loaded, _ = load_model(path, trust_edited=True)  # a deliberate edit
    X = np.random.default_rng(SEED).normal(size=(30, 2))
    assert loaded.loglik_by_label(X)["A"] != fitted.loglik_by_label(X)["A"]  # the edit is what was loaded


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d.pop("checksum"),
        lambda d: d["checksum"].update(algorithm="md5"),
        lambda d: d["training"].update(files=["someone else's"]),
        lambda d: d["params"].update(random_state=d["params"]["random_state"] + 1),
    ],
    ids=["no checksum", "other algorithm", "training files", "a parameter"],
)
def test_every_field_is_covered(fitted, tmp_path, edit) -> None:
    with pytest.raises(ModelError, match="checksum"):
        load_model(_tampered(tmp_path, fitted, edit))


def test_the_checksum_survives_load_and_save_and_is_generic_over_kinds(fitted, tmp_path) -> None:
    first = save_model(tmp_path / "a.json", fitted)
    loaded, doc = load_model(first)
    again = save_model(tmp_path / "b.json", loaded)
    assert json.loads(again.read_text())["checksum"] == doc["checksum"]
    assert len(doc["checksum"]["value"]) == 64 and doc["checksum"]["algorithm"] == "sha256"
    reformatted = tmp_path / "c.json"  # whitespace and key order are not part of the parameters
    reformatted.write_text(json.dumps(doc, indent=4, sort_keys=True))
    load_model(reformatted)
    rng = np.random.default_rng(SEED)
    hist = make_classifier("histogram", bins=5).fit([rng.normal(0, 1, (40, 3)), rng.normal(2, 1, (40, 3))], ["a", "b"])
    hdoc = json.loads(save_model(tmp_path / "h.json", hist).read_text())
    hdoc["models"]["a"]["prob"][0][0], hdoc["models"]["a"]["prob"][0][1] = (
        hdoc["models"]["a"]["prob"][0][1],
        hdoc["models"]["a"]["prob"][0][0],
    )
    (tmp_path / "h2.json").write_text(json.dumps(hdoc))  # still sums to 1: only the checksum tells
    with pytest.raises(ModelError, match="edited or corrupted"):
        load_model(tmp_path / "h2.json")
