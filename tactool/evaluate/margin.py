"""Margins of log-likelihood: Table I and footnote 4 of the face paper.

The margin of a scored sequence is the log-likelihood of its true label's model minus the best
log-likelihood of any other label (the best if misclassified, the second best otherwise), so it
is positive exactly when the classification is correct. Table I reports, per face, the mean ±
std over ten runs and ten trajectories, i.e. over all (run, trajectory) pairs of that face.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from tactool.evaluate.report import Prediction
from tactool.models.base import margin as margin_of


def margins(predictions: Iterable[Prediction]) -> dict[str, Any]:
    """The ``margin --json`` document of ../shared/CLI.md.

    ``per_label[L] = {"mean", "std", "n", "negative"}`` over every run and sequence of L
    (std with ddof=0; ``negative`` counts misclassifications); ``trajectories`` lists each
    sequence's margin in each run, in run order.
    """
    per_traj: dict[str, dict[str, Any]] = {}
    for p in sorted(predictions, key=lambda p: p.run):
        entry = per_traj.setdefault(p.file, {"file": p.file, "label": p.label, "margins": []})
        entry["margins"].append(float(margin_of(p.loglik, p.label)))
    by_label: dict[str, list[float]] = {}
    for entry in per_traj.values():
        by_label.setdefault(entry["label"], []).extend(entry["margins"])
    per_label = {
        label: {"mean": float(np.mean(v)), "std": float(np.std(v)), "n": len(v), "negative": int(np.sum(np.less(v, 0)))}
        for label, v in sorted(by_label.items())
    }
    return {"per_label": per_label, "trajectories": list(per_traj.values())}
