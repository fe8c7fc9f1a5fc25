"""Reading a batch of files: every bad file reported, not only the first; partial ones flagged.

A command given 400 files, three of them bad, should say which three, and with
``skip_invalid`` go on with the other 397 and say what it skipped. :func:`load_batch` reads
each file with a caller's function, collects the :class:`~tactool.errors.TactoolError` of each
bad one, then applies the batch-wide check of :func:`tactool.io.complete.peer_reasons` (a face
scan well short of its label's others). Ctrl-C (KeyboardInterrupt) is never collected.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from tactool.errors import BatchError, InputError, PartialSessionError, TactoolError
from tactool.io.complete import mark_partial, partial_of, peer_reasons
from tactool.session import FeatureSet, Session

log = logging.getLogger(__name__)

T = TypeVar("T", Session, FeatureSet)


@dataclass(frozen=True)
class BatchPolicy:
    """What to do with bad files: ``allow_partial`` lets partial sessions through (flagged);
    ``skip_invalid`` goes on without the bad files instead of failing."""

    allow_partial: bool = False
    skip_invalid: bool = False


@dataclass
class BatchReport:
    """``files``: the files kept, in order; ``skipped``: one ``{"file", "problem"}`` per bad file
    left out; ``partial``: file → why it is partial (files let through with ``allow_partial``)."""

    total: int = 0
    files: list[Path] = field(default_factory=list)
    skipped: list[dict[str, str]] = field(default_factory=list)
    partial: dict[str, str] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"skipped": list(self.skipped), "partial": dict(self.partial)}


def _name(exc: TactoolError, path: Path) -> TactoolError:
    """The error, naming the file if it does not already."""
    if exc.path is not None or isinstance(exc, BatchError):
        return exc
    return type(exc)(exc.problem, path)


def raise_for(errors: Sequence[TactoolError], total: int) -> None:
    """One bad file: its own error. Several: a :class:`BatchError` holding each."""
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise BatchError(list(errors), total)


def skip_or_raise(errors: Sequence[TactoolError], policy: BatchPolicy, total: int, report: BatchReport) -> None:
    """Bad files of a batch: all of them in one error, or with ``skip_invalid`` logged and
    listed in ``report.skipped``."""
    if errors and not policy.skip_invalid:
        raise_for(errors, total)
    for err in errors:
        log.warning("skipped %s: %s", err.path, err.problem)
        report.skipped.append({"file": str(err.path), "problem": err.problem})


def load_batch(
    files: Iterable[str | Path],
    load: Callable[[Path], T],
    policy: BatchPolicy = BatchPolicy(),
    advance: Callable[[int], None] | None = None,
) -> tuple[list[T], BatchReport]:
    """Read every file with ``load(path)`` (which raises TactoolError for a bad one).

    ``load`` is expected to honour ``policy.allow_partial`` for each file on its own; the batch
    adds the comparison of face scans with their label's others. Returns the good items, in
    order, and a :class:`BatchReport`. Raises the error of the one bad file, or a
    :class:`BatchError` listing all of them, unless ``policy.skip_invalid``.
    """
    paths = [Path(f) for f in files]
    report = BatchReport(total=len(paths))
    loaded: list[tuple[Path, T]] = []
    errors: list[TactoolError] = []
    for path in paths:
        try:
            loaded.append((path, load(path)))
        except TactoolError as exc:
            errors.append(_name(exc, path))
        if advance is not None:
            advance(1)
    short = peer_reasons([item for _, item in loaded])
    kept: list[tuple[Path, T]] = []
    for i, (path, item) in enumerate(loaded):
        if i in short and partial_of(item) is None:
            if not policy.allow_partial:
                errors.append(
                    PartialSessionError(f"partial session: {short[i]} (--allow-partial analyses it anyway)", path)
                )
                continue
            log.warning("%s: partial session, analysed anyway: %s", path, short[i])
            mark_partial(item, short[i])
        kept.append((path, item))
        report.files.append(path)
        reason = partial_of(item)
        if reason is not None:
            report.partial[str(path)] = reason
    skip_or_raise(errors, policy, len(paths), report)
    if not kept:
        raise InputError(f"no usable input: all {len(paths)} files are bad")
    if errors:
        log.warning("skipped %d of %d files (--skip-invalid)", len(errors), len(paths))
    return [item for _, item in kept], report


def annotate(doc: Any, report: BatchReport, *, skipped_as_items: bool = False) -> Any:
    """Add the batch's ``partial`` flags and ``skipped`` files to a JSON document of results.

    Every object with a ``"file"`` (a list of them, or under ``"trajectories"``) whose file is
    partial gets ``"partial": true`` and ``"partial_reason"``; whole files keep the contract's
    keys. A document that is an object gets
    ``"skipped"`` when files were skipped; a list gets one ``{"file", "skipped": true, "problem"}``
    item per skipped file when ``skipped_as_items`` (classify's list stays a list).
    """
    partial = report.partial

    def flag(item: dict[str, Any]) -> None:
        reason = partial.get(str(item.get("file")))
        if reason is not None:
            item["partial"] = True
            item["partial_reason"] = reason

    if isinstance(doc, list):
        for item in doc:
            if isinstance(item, dict) and "file" in item:
                flag(item)
        if skipped_as_items:
            doc.extend({"file": s["file"], "skipped": True, "problem": s["problem"]} for s in report.skipped)
        return doc
    for item in doc.get("trajectories", []):
        if isinstance(item, dict) and "file" in item:
            flag(item)
    if report.skipped:
        doc["skipped"] = list(report.skipped)
    return doc


def describe_batch(
    files: Iterable[str | Path], policy: BatchPolicy = BatchPolicy()
) -> tuple[list[dict[str, Any]], BatchReport]:
    """``tactool info``: :func:`tactool.io.file_info` of every file, every unreadable file named.

    Partial sessions are described, not refused (``info`` is where to look at them); the batch
    comparison of face scans with their label's others adds to ``partial_reason``.
    """
    from tactool.io.reader import describe_file

    paths = [Path(f) for f in files]
    report = BatchReport(total=len(paths))
    rows: list[dict[str, Any]] = []
    items: list[Session | FeatureSet] = []
    errors: list[TactoolError] = []
    for path in paths:
        try:
            row, item = describe_file(path)
        except TactoolError as exc:
            errors.append(_name(exc, path))
            continue
        rows.append(row)
        items.append(item)
        report.files.append(path)
    skip_or_raise(errors, policy, len(paths), report)
    for i, reason in peer_reasons(items).items():
        if not rows[i]["partial"]:
            rows[i]["partial"], rows[i]["partial_reason"] = True, reason
    for row in rows:
        if row["partial"]:
            report.partial[row["file"]] = row["partial_reason"]
    return rows, report


def info_document(rows: Sequence[dict[str, Any]], report: BatchReport) -> list[dict[str, Any]]:
    """``tactool info --json``: the rows of :func:`describe_batch`, then one
    ``{"file", "skipped": true, "problem"}`` per file it skipped."""
    return [*rows, *({"file": s["file"], "skipped": True, "problem": s["problem"]} for s in report.skipped)]


def format_info(rows: Sequence[dict[str, Any]]) -> str:
    """``tactool info``'s table of :func:`describe_batch` rows (one column per topic, its message
    count), then one line per partial file saying why."""
    from tactool.table import format_table

    topics = sorted({t for r in rows for t in r["messages"]})
    headers = ["file", "label", "experiment", "source", "duration_s", *topics, "clean", "partial"]
    table = [
        [
            r["file"],
            r["label"],
            r["experiment"],
            r["source"],
            r["duration_s"],
            *(r["messages"].get(t, 0) for t in topics),
            "yes" if r["clean"] else "no",
            "yes" if r["partial"] else "no",
        ]
        for r in rows
    ]
    partial = [f"{r['file']}: partial: {r['partial_reason']}" for r in rows if r["partial"]]
    return "\n".join([format_table(headers, table), *partial])
