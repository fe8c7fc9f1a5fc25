"""From per-run predictions to the ``crossval --json`` document (../shared/CLI.md).

This is the contract every protocol fills, whatever the classifier:

* a protocol (Algorithm 1 of the face paper, the tap paper's first-tap protocol, ...) returns a
  ``list[Prediction]``: one record per scored sequence per run;
* :func:`summarize` turns that list into the CLI.md dictionary (accuracy, per-label statistics
  over runs, misclassified counts, confusion, per-trajectory results), which the CLI prints as
  a table or as JSON.

A protocol that has a single deterministic run (first-tap) simply uses ``run=0`` everywhere.
Protocol-specific facts about a sequence (a tap's x position, the number of samples used by an
early decision) go into :attr:`Prediction.info`; :func:`summarize` copies them into that
sequence's entry of ``"trajectories"`` so that table formatters can use them.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Prediction:
    """One scored sequence in one run of a protocol.

    ``file``: the session's file (as given on the command line); it identifies the sequence.
    ``label``: the true label. ``predicted``: the winner-take-all label (argmax of ``loglik``).
    ``loglik``: natural-log likelihood of the sequence under each label's model, as scored in
    this run (for Algorithm 1 the own label's entry is the leave-one-out model's).
    ``run``: the run index, from 0. ``info``: JSON-serialisable extras, e.g. ``{"x_mm": 3.0}``.
    """

    file: str
    label: str
    predicted: str
    loglik: dict[str, float]
    run: int = 0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def correct(self) -> bool:
        return self.predicted == self.label

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Prediction:
        return cls(
            file=d["file"],
            label=d["label"],
            predicted=d["predicted"],
            loglik={k: float(v) for k, v in d["loglik"].items()},
            run=int(d.get("run", 0)),
            info=dict(d.get("info", {})),
        )


def predicted_label(loglik: dict[str, float]) -> str:
    """Winner-take-all (face paper Sec. III-B; tap paper Eq. 2); ties go to the first label in sorted order."""
    return max(sorted(loglik), key=lambda k: loglik[k])


def _quantiles(values: Sequence[float]) -> dict[str, float]:
    a = np.asarray(values, dtype=float)
    q1, median, q3 = np.percentile(a, [25, 50, 75])  # linear interpolation between order statistics
    return {"median": float(median), "q1": float(q1), "q3": float(q3), "min": float(a.min()), "max": float(a.max())}


def summarize(
    predictions: Iterable[Prediction],
    *,
    classifier: str,
    protocol: str,
    labels: Sequence[str] | None = None,
    grid: list[dict[str, Any]] | None = None,
    seconds: float | None = None,
    degenerate: dict[str, int] | None = None,
    params: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``crossval --json`` dictionary of ../shared/CLI.md.

    * ``accuracy``: correct / scored, over all runs and sequences.
    * ``per_label[L]``: ``accuracy`` over all runs; ``median, q1, q3, min, max`` of the per-run
      accuracies of label L (the numbers behind the face paper's Fig. 7 boxplot).
    * ``misclassified``: errors per run, ``mean`` and ``std`` (population std, ddof=0) over runs,
      ``best_run`` = the fewest errors of any run (the paper's "best performance across the 10
      runs is 2 misclassified"), plus ``per_run`` (list) and ``out_of`` (sequences per run).
    * ``confusion``: rows are true labels, columns predicted labels, counts summed over runs.
    * ``trajectories``: per sequence ``file, label, runs, correct_runs`` and ``predicted`` =
      counts of the *wrong* labels it was given (empty when always correct), plus its ``info``.
    * ``grid``, ``degenerate``, ``params`` are copied when given; ``seconds`` is the wall time.
    """
    preds = list(predictions)
    if not preds:
        raise ValueError("no predictions to summarize")
    all_labels = sorted({p.label for p in preds} | {p.predicted for p in preds} | set(labels or ()))
    if labels is not None:
        all_labels = list(labels) + [x for x in all_labels if x not in labels]
    runs = sorted({p.run for p in preds})
    index = {lab: i for i, lab in enumerate(all_labels)}

    confusion = np.zeros((len(all_labels), len(all_labels)), dtype=int)
    per_run_label: dict[tuple[int, str], list[bool]] = defaultdict(list)
    errors_per_run: Counter[int] = Counter({r: 0 for r in runs})
    scored_per_run: Counter[int] = Counter()
    traj: dict[str, dict[str, Any]] = {}
    for p in preds:
        confusion[index[p.label], index[p.predicted]] += 1
        per_run_label[(p.run, p.label)].append(p.correct)
        scored_per_run[p.run] += 1
        if not p.correct:
            errors_per_run[p.run] += 1
        entry = traj.setdefault(
            p.file, {"file": p.file, "label": p.label, "runs": 0, "correct_runs": 0, "predicted": Counter()}
        )
        entry["runs"] += 1
        if p.correct:
            entry["correct_runs"] += 1
        else:
            entry["predicted"][p.predicted] += 1
        for k, v in p.info.items():
            entry.setdefault(k, v)

    per_label: dict[str, dict[str, float]] = {}
    for lab in all_labels:
        rates = [float(np.mean(per_run_label[(r, lab)])) for r in runs if per_run_label.get((r, lab))]
        if not rates:
            continue
        n = sum(len(per_run_label[(r, lab)]) for r in runs)
        ok = sum(sum(per_run_label[(r, lab)]) for r in runs)
        per_label[lab] = {"accuracy": ok / n, **_quantiles(rates)}

    errors = np.array([errors_per_run[r] for r in runs], dtype=float)
    out: dict[str, Any] = {
        "classifier": classifier,
        "protocol": protocol,
        "runs": len(runs),
        "labels": all_labels,
        "accuracy": float(np.mean([p.correct for p in preds])),
        "per_label": per_label,
        "misclassified": {
            "mean": float(errors.mean()),
            "std": float(errors.std()),
            "best_run": int(errors.min()),
            "per_run": [int(e) for e in errors],
            "out_of": int(max(scored_per_run.values())),
        },
        "confusion": {"labels": all_labels, "counts": confusion.tolist()},
        "trajectories": [{**e, "predicted": dict(sorted(e["predicted"].items()))} for e in traj.values()],
    }
    if grid is not None:
        out["grid"] = grid
    if degenerate is not None:
        out["degenerate"] = dict(degenerate)
    if params is not None:
        out["params"] = dict(params)
    if seconds is not None:
        out["seconds"] = round(float(seconds), 3)
    return out
