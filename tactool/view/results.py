"""Results in Rerun: the JSON documents of ``crossval --json`` and ``margin --json``.

Every result view is static (timeline-independent), so it reads the same whatever timeline
is selected. ``R`` = ``/results/<file stem>``:

* crossval (face paper Fig. 7): ``R/accuracy`` BarChart of the per-label accuracy over all
  runs; ``R/boxplot/...`` a box plot drawn with lines (median red, quartiles blue, whiskers to
  min and max over runs, as in Fig. 7); ``R/confusion`` the confusion matrix as a Tensor
  (rows true, columns predicted, summed over runs) and ``R/confusion_table`` as a table;
  ``R/summary`` a text summary.
* crossval of taps (tap paper Fig. 5): ``R/taps/<scenario>/<label>`` BarChart over the tap
  position x in mm: +1 where the tap was classified as edge, -1 as plane (the fraction of
  runs: ``(edge - plane) / runs``), one chart per true class.
* margin (face paper Fig. 8 and Table I): ``R/margin_run1/<label>`` BarChart of each
  trajectory's margin in the first run (trajectories numbered from 1 in file order),
  ``R/margin_run1/negative`` the negative ones in red; ``R/mean_margin`` BarChart of the mean
  margin per label; ``R/summary`` a table of mean and std per label and of the trajectories
  with negative margins.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from tactool.errors import TactoolError
from tactool.view.features import label_color
from tactool.view.inputs import Result, ResultKind, entity_name

log = logging.getLogger(__name__)

RED = [214, 39, 40]
BLUE = [31, 119, 180]
GREY = [150, 150, 150]
TAP_LABELS = {"plane", "edge"}


@dataclass
class ResultEntry:
    """What was logged for one result document; the blueprint lays its views out from these."""

    path: str
    kind: ResultKind
    title: str
    views: list[str] = field(default_factory=list)  # "accuracy", "boxplot", "confusion", "taps/<scenario>", ...


def log_results(rec: rr.RecordingStream, results: list[Result]) -> list[ResultEntry]:
    entries = []
    names: dict[str, int] = {}
    for result in results:
        name = result.name
        names[name] = names.get(name, 0) + 1
        if names[name] > 1:
            name = f"{name}_{names[name]}"
        entry = ResultEntry(f"/results/{name}", result.kind, result.path.name)
        try:
            if result.kind is ResultKind.CROSSVAL:
                _log_crossval(rec, entry, result.doc, result.path)
            else:
                _log_margin(rec, entry, result.doc)
        except (KeyError, TypeError, ValueError) as exc:
            raise TactoolError(f"unexpected {result.kind.value} document: {type(exc).__name__}: {exc}",
                               result.path) from None  # fmt: skip
        entries.append(entry)
    return entries


def _text(rec: rr.RecordingStream, path: str, markdown: str) -> None:
    rec.log(path, rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)


def _labels(doc: dict[str, Any]) -> list[str]:
    labels = [x for x in doc.get("labels", []) if x in doc["per_label"]]
    return labels + [x for x in doc["per_label"] if x not in labels]


# --- crossval ---------------------------------------------------------------------------------


def _log_crossval(rec: rr.RecordingStream, entry: ResultEntry, doc: dict[str, Any], path: Path) -> None:
    labels = _labels(doc)
    per_label = doc["per_label"]
    accuracy = np.array([per_label[x]["accuracy"] for x in labels], dtype=np.float64)
    rec.log(f"{entry.path}/accuracy", rr.BarChart(accuracy, color=BLUE), static=True)
    entry.views.append("accuracy")
    if all(k in per_label[x] for x in labels for k in ("median", "q1", "q3", "min", "max")):
        _log_boxplot(rec, f"{entry.path}/boxplot", labels, per_label)
        entry.views.append("boxplot")
    if "confusion" in doc:
        _log_confusion(rec, entry.path, doc["confusion"])
        entry.views.append("confusion")
    rows = [f"| {x} | {per_label[x]['accuracy']:.1%} | " + " | ".join(
        f"{per_label[x][k]:.2f}" if k in per_label[x] else "" for k in ("median", "q1", "q3", "min", "max")) + " |"
        for x in labels]  # fmt: skip
    mis = doc.get("misclassified", {})
    lines = [
        f"**{doc.get('classifier', '?')}**, protocol {doc.get('protocol', '?')}, {doc.get('runs', '?')} runs: "
        f"accuracy **{doc.get('accuracy', float('nan')):.1%}**",
        "",
        "| label | accuracy | median | q1 | q3 | min | max |",
        "|---|---|---|---|---|---|---|",
        *rows,
    ]
    if mis:
        lines += ["", f"misclassified per run: {mis.get('mean', 0):.2f} ± {mis.get('std', 0):.2f}"
                      f" (best run: {mis.get('best_run', '?')})"]  # fmt: skip
    _text(rec, f"{entry.path}/summary", "\n".join(lines))
    entry.views.append("summary")
    if _is_tap(doc):
        for scenario in _log_taps(rec, entry.path, doc, path):
            entry.views.append(f"taps/{scenario}")


#: Box plot geometry in the 2D view's units, where y runs over 0..100 (%): label spacing, box width.
BOX_SPACING = 30.0
BOX_WIDTH = 16.0


def _log_boxplot(rec: rr.RecordingStream, root: str, labels: list[str], per_label: dict[str, Any]) -> None:
    """Fig. 7 of the face paper, drawn in a 2D view: labels along x, accuracy in % up.

    Rerun's 2D views point y down and keep the aspect ratio, so y = 100 - accuracy% and the
    labels are spaced to make the plot about as wide as it is tall."""
    def y(v: float) -> float:
        return 100.0 - 100.0 * v

    half, quarter = BOX_WIDTH / 2, BOX_WIDTH / 4
    boxes, medians, whiskers = [], [], []
    for i, lab in enumerate(labels):
        s = per_label[lab]
        xc = i * BOX_SPACING
        x0, x1 = xc - half, xc + half
        boxes.append([[x0, y(s["q1"])], [x1, y(s["q1"])], [x1, y(s["q3"])], [x0, y(s["q3"])], [x0, y(s["q1"])]])
        medians.append([[x0, y(s["median"])], [x1, y(s["median"])]])
        whiskers += [[[xc, y(s["q3"])], [xc, y(s["max"])]], [[xc, y(s["q1"])], [xc, y(s["min"])]],
                     [[xc - quarter, y(s["max"])], [xc + quarter, y(s["max"])]],
                     [[xc - quarter, y(s["min"])], [xc + quarter, y(s["min"])]]]  # fmt: skip
    rec.log(f"{root}/quartiles", rr.LineStrips2D(boxes, colors=[BLUE], radii=0.6), static=True)
    rec.log(f"{root}/median", rr.LineStrips2D(medians, colors=[RED], radii=0.9), static=True)
    rec.log(f"{root}/whiskers", rr.LineStrips2D(whiskers, colors=[[20, 20, 20]], radii=0.4), static=True)
    left, right = -BOX_SPACING / 2 - half, (len(labels) - 1) * BOX_SPACING + BOX_SPACING / 2
    ticks = (0.0, 0.25, 0.5, 0.75, 1.0)
    rec.log(f"{root}/grid", rr.LineStrips2D([[[left, y(v)], [right, y(v)]] for v in ticks], colors=[[200, 200, 200]],
                                            radii=0.2), static=True)  # fmt: skip
    rec.log(f"{root}/ticks", rr.Points2D([[left, y(v)] for v in ticks], labels=[f"{v:.0%}" for v in ticks],
                                         radii=0.3, colors=[[90, 90, 90]]), static=True)  # fmt: skip
    rec.log(f"{root}/labels", rr.Points2D([[i * BOX_SPACING, y(0.0) + 8] for i in range(len(labels))], labels=labels,
                                          radii=0.3, colors=[[0, 0, 0]]), static=True)  # fmt: skip


def _log_confusion(rec: rr.RecordingStream, root: str, confusion: dict[str, Any]) -> None:
    labels = list(confusion["labels"])
    counts = np.asarray(confusion["counts"], dtype=np.int64)  # (true, predicted)
    if counts.shape != (len(labels), len(labels)):
        raise ValueError(f"confusion counts have shape {counts.shape}, expected {len(labels)}x{len(labels)}")
    # Tensor is logged per row (it cannot be batched through send_columns in 0.41); it is static anyway
    rec.log(f"{root}/confusion", rr.Tensor(counts, dim_names=["true", "predicted"]), static=True)
    header = "| true \\ predicted | " + " | ".join(labels) + " |"
    rule = "|---" * (len(labels) + 1) + "|"
    body = [f"| **{lab}** | " + " | ".join(str(v) for v in row) + " |" for lab, row in zip(labels, counts.tolist(), strict=True)]
    _text(rec, f"{root}/confusion_table", "\n".join([header, rule, *body]))


def _is_tap(doc: dict[str, Any]) -> bool:
    return set(doc.get("labels", [])) <= TAP_LABELS or any("x_mm" in t for t in doc.get("trajectories", []))


def _tap_x_and_scenario(traj: dict[str, Any], doc_path: Path) -> tuple[float | None, str]:
    """A tap's position (mm) and scenario: from the trajectory's info, else from its file."""
    file = Path(traj["file"])
    x = traj.get("x_mm")
    scenario = traj.get("scenario")
    if x is None or scenario is None:
        for candidate in (file, doc_path.parent / file):
            if candidate.is_file():
                try:
                    from tactool.io.reader import meta_from_record, scan

                    scanned = scan(candidate)
                    meta = meta_from_record(candidate, scanned.metadata.get("tactool.session"))
                    x = meta.params.get("x_mm") if x is None else x
                    scenario = scenario or meta.params.get("scenario")
                except TactoolError as exc:
                    log.info("%s: cannot read its tap position: %s", candidate, exc)
                break
    return (None if x is None else float(x)), entity_name(str(scenario or file.parent.name or "taps"))


def _log_taps(rec: rr.RecordingStream, root: str, doc: dict[str, Any], path: Path) -> list[str]:
    """Tap paper Fig. 5: the class given to each tap along its position."""
    up = "edge" if "edge" in doc.get("labels", []) else _labels(doc)[0]
    bars: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for n, traj in enumerate(doc["trajectories"]):
        x, scenario = _tap_x_and_scenario(traj, path)
        runs = int(traj.get("runs", 1)) or 1
        wrong = dict(traj.get("predicted", {}))
        up_runs = (int(traj["correct_runs"]) if traj["label"] == up else 0) + int(wrong.get(up, 0))
        value = (2 * up_runs - runs) / runs  # +1 always `up` (edge), -1 never
        bars.setdefault((scenario, traj["label"]), []).append((float(n) if x is None else x, value))
    labels = sorted({label for _, label in bars})
    scenarios = []
    for (scenario, label), points in sorted(bars.items()):
        points.sort()
        xs = np.array([p[0] for p in points])
        step = float(np.min(np.diff(xs))) if len(xs) > 1 and np.min(np.diff(xs)) > 0 else 1.0
        shift = 0.2 * step * (labels.index(label) - (len(labels) - 1) / 2)  # classes side by side where x is shared
        rec.log(f"{root}/taps/{scenario}/{label}", rr.BarChart(np.array([p[1] for p in points]), abscissa=xs + shift,
                widths=[0.35 * step] * len(xs),
                color=label_color(["plane", "edge"], label) if label in TAP_LABELS else GREY), static=True)  # fmt: skip
        if scenario not in scenarios:
            scenarios.append(scenario)
    return scenarios


# --- margin -----------------------------------------------------------------------------------


def _log_margin(rec: rr.RecordingStream, entry: ResultEntry, doc: dict[str, Any]) -> None:
    labels = _labels(doc)
    trajectories = doc["trajectories"]
    first = np.array([float(t["margins"][0]) if t["margins"] else np.nan for t in trajectories])  # (N,) run 1
    number = np.arange(1, len(trajectories) + 1, dtype=np.float64)
    traj_labels = [t["label"] for t in trajectories]
    for lab in labels:
        mine = np.array([x == lab for x in traj_labels])
        if not mine.any():
            continue
        values = np.where(mine & (first > 0), first, 0.0)[mine]
        rec.log(f"{entry.path}/margin_run1/{entity_name(lab)}", rr.BarChart(values, abscissa=number[mine],
                color=label_color(labels, lab)), static=True)  # fmt: skip
    negative = first < 0
    rec.log(f"{entry.path}/margin_run1/negative", rr.BarChart(np.where(negative, first, 0.0), abscissa=number, color=RED),
            static=True)  # fmt: skip
    entry.views.append("margin_run1")
    means = np.array([float(doc["per_label"][x]["mean"]) for x in labels])
    rec.log(f"{entry.path}/mean_margin", rr.BarChart(means, color=BLUE), static=True)
    entry.views.append("mean_margin")
    lines = ["| label | margin of log-likelihood (mean ± std) |", "|---|---|"]
    lines += [f"| {x} | {doc['per_label'][x]['mean']:.2f} ± {doc['per_label'][x].get('std', float('nan')):.2f} |"
              for x in labels]  # fmt: skip
    bad = [(i + 1, t) for i, t in enumerate(trajectories) if any(m < 0 for m in t["margins"])]
    lines += ["", f"Bars in the first-run chart are trajectories 1..{len(trajectories)} in file order; "
              f"{int(negative.sum())} negative (misclassified) in run 1, in red.", ""]  # fmt: skip
    if bad:
        lines += ["| # | file | label | runs with a negative margin |", "|---|---|---|---|"]
        lines += [f"| {i} | {t['file']} | {t['label']} | {sum(m < 0 for m in t['margins'])} of {len(t['margins'])} |"
                  for i, t in bad]  # fmt: skip
    _text(rec, f"{entry.path}/summary", "\n".join(lines))
    entry.views.append("summary")

