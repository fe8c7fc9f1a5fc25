"""Safe model files: one JSON document, no pickle, a format version, validated on load.

Layout (format_version 1)::

    {"format": "tactool-model", "format_version": 1, "kind": "hmm", "tactool_version": "0.1.0",
     "params": {...constructor parameters...}, "labels": ["Doll1", ...],
     "models": {"Doll1": {...ClassModel.to_state()...}, ...},
     "features": {...how the training features were made: coordinate, channels, preprocessing...},
     "training": {"files": [...], "sequences": {"Doll1": 10, ...}}}

Both classifiers use it. ``kind`` picks the class from :data:`REGISTRY` (import paths, imported
lazily, so that a kind whose module does not exist yet costs nothing until a file needs it).
Loading rebuilds every label's model through the class's ``class_model_from_state``, which
validates shapes, finiteness, probabilities and covariances; any problem is a
:class:`ModelError` that names the file. Only JSON is ever parsed: a model file cannot run code.
"""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

from tactool import __version__
from tactool.errors import ModelError
from tactool.io._files import atomic_write_text
from tactool.models.base import PerClassClassifier

FORMAT = "tactool-model"
FORMAT_VERSION = 1

#: kind → "module:Class". The histogram classifier is the tap side's (tactool/models/histogram.py).
REGISTRY: dict[str, str] = {
    "hmm": "tactool.models.hmm:GMMHMMClassifier",
    "histogram": "tactool.models.histogram:HistogramClassifier",
}


def register(kind: str, target: str) -> None:
    """Add a classifier kind: ``target`` is ``"package.module:ClassName"``."""
    REGISTRY[kind] = target


def classifier_class(kind: str) -> type[PerClassClassifier]:
    """The class registered for ``kind``; ModelError if unknown or not importable."""
    if kind not in REGISTRY:
        raise ModelError(f"unknown classifier kind {kind!r}; known: {', '.join(sorted(REGISTRY))}")
    module_name, _, attr = REGISTRY[kind].partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ModelError(f"classifier kind {kind!r} is not available ({REGISTRY[kind]}: {exc})") from None
    return cls


def make_classifier(kind: str, **params: Any) -> PerClassClassifier:
    """A new, unfitted classifier of ``kind``; parameters it does not take are dropped."""
    import inspect

    cls = classifier_class(kind)
    accepted = set(inspect.signature(cls.__init__).parameters) - {"self"}
    return cls(**{k: v for k, v in params.items() if k in accepted and v is not None})


def _finite_json(obj: Any) -> Any:
    """JSON has no NaN/inf; store them as null (they only appear in informational fields)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_json(v) for v in obj]
    return obj


def to_document(clf: PerClassClassifier, features: dict[str, Any] | None = None,
                training: dict[str, Any] | None = None) -> dict[str, Any]:  # fmt: skip
    """The JSON-serialisable document of a fitted classifier."""
    clf._check_fitted()
    return _finite_json({
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": clf.kind,
        "tactool_version": __version__,
        "params": clf.get_params(),
        "labels": list(clf.labels_),
        "models": {label: clf.models_[label].to_state() for label in clf.labels_},
        "features": features or {},
        "training": training or {},
    })  # fmt: skip


def from_document(doc: Any, path: str | Path | None = None) -> tuple[PerClassClassifier, dict[str, Any]]:
    """Rebuild and validate a classifier. Returns it and the whole document (for ``features``)."""
    try:
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ModelError("not a tactool model file (no \"format\": \"tactool-model\")")
        version = doc.get("format_version")
        if version != FORMAT_VERSION:
            raise ModelError(f"format_version {version!r} is not supported (this tactool reads {FORMAT_VERSION})")
        kind = doc.get("kind")
        params = doc.get("params")
        labels = doc.get("labels")
        models = doc.get("models")
        if not isinstance(params, dict) or not isinstance(labels, list) or not isinstance(models, dict):
            raise ModelError("params, labels and models must be an object, a list and an object")
        if not labels or sorted(labels) != sorted(models):
            raise ModelError(f"labels {labels} do not match the models {sorted(models)}")
        clf = make_classifier(str(kind), **params)
        clf.labels_ = sorted(labels)
        rebuilt = {}
        for label in clf.labels_:
            try:
                rebuilt[label] = type(clf).class_model_from_state(models[label], params)
            except ModelError as exc:
                raise ModelError(f"model of label {label!r}: {exc.problem}") from None
        clf.models_ = rebuilt
        return clf, doc
    except ModelError as exc:
        raise ModelError(exc.problem, path) from None


def save_model(path: str | Path, clf: PerClassClassifier, *, features: dict[str, Any] | None = None,
               training: dict[str, Any] | None = None, force: bool = False) -> Path:  # fmt: skip
    """Write the model atomically as JSON; refuses to overwrite without ``force``."""
    doc = to_document(clf, features, training)
    atomic_write_text(path, json.dumps(doc, indent=1, allow_nan=False) + "\n", force=force)
    return Path(path)


def load_model(path: str | Path) -> tuple[PerClassClassifier, dict[str, Any]]:
    """Read and validate a model file. ModelError names the file and the problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError("no such model file", path) from None
    except UnicodeDecodeError:
        raise ModelError("not valid JSON (not UTF-8 text; model files are JSON, never pickle)", path) from None
    except OSError as exc:
        raise ModelError(f"cannot be read: {exc.strerror}", path) from None
    try:
        doc = json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(f"{c} is not allowed")))
    except ValueError as exc:
        raise ModelError(f"not valid JSON: {exc}", path) from None
    return from_document(doc, path)
