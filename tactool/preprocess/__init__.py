"""Preprocessing: sessions in, feature sequences out; the experiment picks the steps.

* face scans (``Experiment.FACE_SCAN``): :mod:`tactool.preprocess.face` (face paper Sec. III-A);
* taps (``Experiment.TAP``): :func:`tactool.preprocess.tap.preprocess_tap` (tap paper).

:func:`load_features` is what ``train``, ``classify``, ``crossval`` and ``margin`` use: it accepts
raw recordings and feature files alike, and preprocesses raw ones on the fly.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from tactool.errors import FeatureError, TactoolError
from tactool.session import Experiment, FeatureSet, Session

log = logging.getLogger(__name__)

#: Parameters that only the face-scan steps take (the CLI's --grid, --frac and --lowess-robust).
FACE_PARAMS = ("grid", "frac", "lowess_robust")


def preprocess_session(session: Session, *, path: str | Path | None = None, **params: Any) -> FeatureSet:
    """Features of one session, by its experiment. ``params`` left as None take their defaults.

    ``path`` only names the file in errors and provenance. Face parameters given for a tap
    session (or the reverse) are ignored with a log message.
    """
    given = {k: v for k, v in params.items() if v is not None}
    try:
        if session.meta.experiment is Experiment.FACE_SCAN:
            from tactool.preprocess.face import preprocess_face

            unknown = set(given) - set(FACE_PARAMS)
            if unknown:
                log.info("%s: face scans ignore %s", path, ", ".join(sorted(unknown)))
            features = preprocess_face(session, **{k: v for k, v in given.items() if k in FACE_PARAMS})
        elif session.meta.experiment is Experiment.TAP:
            from tactool.preprocess.tap import preprocess_tap

            ignored = set(given) & set(FACE_PARAMS)
            if ignored:
                log.info("%s: taps ignore %s", path, ", ".join(sorted(ignored)))
            features = preprocess_tap(session, **{k: v for k, v in given.items() if k not in FACE_PARAMS})
        else:  # pragma: no cover - the enum has two members
            raise FeatureError(f"unknown experiment {session.meta.experiment!r}")
    except TactoolError as exc:
        if exc.path is None and path is not None:
            raise type(exc)(exc.problem, path) from None
        raise
    if path is not None:
        features.provenance = {"source_file": str(path), **features.provenance}
    return features


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_one(path: str | Path, **params: Any) -> FeatureSet:
    """One file as features: a feature file as it is, a raw recording preprocessed."""
    from tactool.io import read_any

    item = read_any(path)
    if isinstance(item, FeatureSet):
        features = item
    else:
        features = preprocess_session(item, path=path, **params)
        features.provenance["source_sha256"] = file_sha256(path)
    # the name reports use for this sequence: the file as the user gave it (not written out)
    features.provenance["file"] = str(path)
    return features


def load_features(paths: Iterable[str | Path], advance: Callable[[int], None] | None = None,
                  **params: Any) -> list[FeatureSet]:  # fmt: skip
    """Features of every file under ``paths`` (files, or folders searched for ``*.mcap``).

    Raw recordings are preprocessed with ``params`` (None or absent: the defaults); feature
    files are read as they are. ``advance(1)`` is called after each file (a progress bar).
    """
    from tactool.io import expand_paths

    out = []
    for p in expand_paths(paths):
        out.append(load_one(p, **params))
        if advance:
            advance(1)
    return out


def preprocess_files(paths: Iterable[str | Path], out_dir: str | Path, *, force: bool = False,
                     advance: Callable[[int], None] | None = None, **params: Any) -> list[Path]:  # fmt: skip
    """``tactool preprocess``: one feature MCAP per raw recording, written under ``out_dir``.

    Output names mirror the inputs: ``<out_dir>/<label>/<stem>.mcap``. The provenance records the
    input file, its SHA-256 and the parameters. Inputs that are feature files already are refused.
    """
    from tactool.errors import InputError
    from tactool.io import expand_paths, read_session, write_features

    out_dir = Path(out_dir)
    written = []
    files = expand_paths(paths)
    targets: dict[Path, Path] = {}
    for p in files:
        session = read_session(p)
        target = out_dir / session.meta.label / p.name
        if target in targets.values():
            raise InputError(f"two inputs would both be written to {target}", p)
        targets[p] = target
        features = preprocess_session(session, path=p, **params)
        features.provenance["source_sha256"] = file_sha256(p)
        written.append(write_features(target, features, force=force))
        if advance:
            advance(1)
    return written
