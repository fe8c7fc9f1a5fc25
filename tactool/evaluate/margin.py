"""Margins of log-likelihood: Table I and footnote 4 of the face paper.

The margin of a scored sequence is the log-likelihood of its true label's model minus the best
log-likelihood of any other label (the best if misclassified, the second best otherwise), so it
is positive exactly when the classification is correct. Table I reports, per face, a mean ±
a spread "over ten runs and ten trajectories". Two spreads are given here:

* ``std``: over all (run, trajectory) pairs of the face: how much one trajectory's margin
  varies, between trajectories and runs;
* ``std_of_run_means``: the standard deviation, over runs, of each run's mean margin over the
  face's trajectories: how much the face's Table I entry would vary from run to run.

The paper's Doll1 row (8.77 ± 1.59 with 23 % of its trajectories misclassified) can only be
the second: 23 % negative values with a mean of 8.77 need a spread over pairs of at least about
4.8 (docs/results.md).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from tactool.evaluate.report import Prediction
from tactool.models.base import margin as margin_of


def margins(predictions: Iterable[Prediction]) -> dict[str, Any]:
    """The ``margin --json`` document of ../shared/CLI.md.

    ``per_label[L] = {"mean", "std", "std_of_run_means", "runs", "n", "negative"}``: mean and
    std over every run and sequence of L, the std over runs of each run's mean over L's
    sequences (both ddof=0; 0 with a single run), the number of runs, the number of scored
    (run, sequence) pairs, and how many are negative (misclassifications). ``trajectories``
    lists each sequence's margin in each run, in run order.
    """
    per_traj: dict[str, dict[str, Any]] = {}
    by_run: dict[str, dict[int, list[float]]] = {}
    for p in sorted(predictions, key=lambda p: p.run):
        entry = per_traj.setdefault(p.file, {"file": p.file, "label": p.label, "margins": []})
        m = float(margin_of(p.loglik, p.label))
        entry["margins"].append(m)
        by_run.setdefault(p.label, {}).setdefault(p.run, []).append(m)
    per_label = {}
    for label, runs in sorted(by_run.items()):
        v = [m for run in sorted(runs) for m in runs[run]]
        run_means = [float(np.mean(runs[run])) for run in sorted(runs)]
        per_label[label] = {
            "mean": float(np.mean(v)),
            "std": float(np.std(v)),
            "std_of_run_means": float(np.std(run_means)),
            "runs": len(run_means),
            "n": len(v),
            "negative": int(np.sum(np.less(v, 0))),
        }
    return {"per_label": per_label, "trajectories": list(per_traj.values())}
