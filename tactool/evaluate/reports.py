"""Typed results of the protocols: what ``crossval`` and ``margin`` report, as dataclasses.

Each report's :meth:`to_dict` is the JSON contract of ../shared/CLI.md (docs/cli.md), and
``from_dict`` reads it back, so a saved ``--json`` document and a report in a notebook are the
same thing. The numbers are computed once, by :func:`tactool.evaluate.report.summarize` and
:func:`tactool.evaluate.margin.margins`; these classes give them names and types.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from tactool.evaluate.report import Prediction, summarize


@dataclass(frozen=True)
class LabelAccuracy:
    """One label's accuracy over all runs, and the quartiles of its per-run accuracies (Fig. 7)."""

    accuracy: float
    median: float
    q1: float
    q3: float
    min: float
    max: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Misclassified:
    """Errors per run: mean and std (ddof 0) over runs, the best run, each run's count, of how many."""

    mean: float
    std: float
    best_run: int
    per_run: list[int]
    out_of: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Confusion:
    """Counts summed over runs; rows are the true labels, columns the predicted ones."""

    labels: list[str]
    counts: list[list[int]]

    def to_dict(self) -> dict[str, Any]:
        return {"labels": list(self.labels), "counts": [list(r) for r in self.counts]}


@dataclass(frozen=True)
class TrajectoryResult:
    """One sequence over the runs: how often it was right, what it was taken for when wrong,
    and what the protocol knows of it (``info``: a tap's position, a partial flag, ...)."""

    file: str
    label: str
    runs: int
    correct_runs: int
    predicted: dict[str, int]
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "label": self.label,
            "runs": self.runs,
            "correct_runs": self.correct_runs,
            "predicted": dict(self.predicted),
            **self.info,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrajectoryResult:
        core = ("file", "label", "runs", "correct_runs", "predicted")
        return cls(
            str(d["file"]),
            str(d["label"]),
            int(d["runs"]),
            int(d["correct_runs"]),
            dict(d["predicted"]),
            {k: v for k, v in d.items() if k not in core},
        )


@dataclass
class CrossvalReport:
    """The result of a cross-validation protocol (Algorithm 1, first-tap, leave-one-out).

    ``predictions`` (every scored sequence of every run) are kept for further analysis
    (margins, plots) but are not part of the JSON. ``extra`` holds keys that a caller added to
    the document (a threshold sweep, files skipped), kept in order after the core ones.
    """

    classifier: str
    protocol: str
    runs: int
    labels: list[str]
    accuracy: float
    per_label: dict[str, LabelAccuracy]
    misclassified: Misclassified
    confusion: Confusion
    trajectories: list[TrajectoryResult]
    grid: list[dict[str, Any]] | None = None
    degenerate: dict[str, int] | None = None
    params: dict[str, Any] | None = None
    seconds: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    predictions: list[Prediction] = field(default_factory=list, repr=False)

    @classmethod
    def from_predictions(cls, predictions: Iterable[Prediction], **kw: Any) -> CrossvalReport:
        """Summarise ``predictions`` (keywords as :func:`tactool.evaluate.report.summarize`)."""
        preds = list(predictions)
        report = cls.from_dict(summarize(preds, **kw))
        report.predictions = preds
        return report

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CrossvalReport:
        """Read a ``crossval --json`` document."""
        core = {
            "classifier",
            "protocol",
            "runs",
            "labels",
            "accuracy",
            "per_label",
            "misclassified",
            "confusion",
            "trajectories",
            "grid",
            "degenerate",
            "params",
            "seconds",
        }
        m = d["misclassified"]
        return cls(
            classifier=str(d["classifier"]),
            protocol=str(d["protocol"]),
            runs=int(d["runs"]),
            labels=[str(x) for x in d["labels"]],
            accuracy=float(d["accuracy"]),
            per_label={k: LabelAccuracy(**v) for k, v in d["per_label"].items()},
            misclassified=Misclassified(
                float(m["mean"]),
                float(m["std"]),
                int(m["best_run"]),
                [int(x) for x in m.get("per_run", [])],
                int(m.get("out_of", 0)),
            ),
            confusion=Confusion(list(d["confusion"]["labels"]), [list(r) for r in d["confusion"]["counts"]]),
            trajectories=[TrajectoryResult.from_dict(t) for t in d["trajectories"]],
            grid=d.get("grid"),
            degenerate=d.get("degenerate"),
            params=d.get("params"),
            seconds=d.get("seconds"),
            extra={k: v for k, v in d.items() if k not in core},
        )

    def to_dict(self) -> dict[str, Any]:
        """The ``crossval --json`` document (../shared/CLI.md)."""
        out: dict[str, Any] = {
            "classifier": self.classifier,
            "protocol": self.protocol,
            "runs": self.runs,
            "labels": list(self.labels),
            "accuracy": self.accuracy,
            "per_label": {k: v.to_dict() for k, v in self.per_label.items()},
            "misclassified": self.misclassified.to_dict(),
            "confusion": self.confusion.to_dict(),
            "trajectories": [t.to_dict() for t in self.trajectories],
        }
        for key in ("grid", "degenerate", "params"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        out.update(self.extra)
        if self.seconds is not None:
            out["seconds"] = self.seconds
        return out

    def run_accuracies(self) -> list[float]:
        """Accuracy of each run (needs ``predictions``)."""
        runs = sorted({p.run for p in self.predictions})
        return [
            sum(p.correct for p in self.predictions if p.run == r) / sum(1 for p in self.predictions if p.run == r)
            for r in runs
        ]


@dataclass(frozen=True)
class MarginStats:
    """Table I of the face paper for one label: margins over every (run, sequence) pair."""

    mean: float
    std: float  # over all (run, sequence) pairs
    std_of_run_means: float  # over runs, of each run's mean margin (comparable to the paper's ±)
    runs: int
    n: int
    negative: int  # misclassified (run, sequence) pairs

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class TrajectoryMargins:
    file: str
    label: str
    margins: list[float]  # one per run, in run order
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"file": self.file, "label": self.label, "margins": list(self.margins), **self.info}


@dataclass
class MarginReport:
    """Footnote 4 and Table I of the face paper: log-likelihood margins per label and sequence."""

    per_label: dict[str, MarginStats]
    trajectories: list[TrajectoryMargins]
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_predictions(cls, predictions: Sequence[Prediction]) -> MarginReport:
        from tactool.evaluate.margin import margins

        return cls.from_dict(margins(predictions))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MarginReport:
        """Read a ``margin --json`` document."""
        trajs = [
            TrajectoryMargins(
                str(t["file"]),
                str(t["label"]),
                [float(m) for m in t["margins"]],
                {k: v for k, v in t.items() if k not in ("file", "label", "margins")},
            )
            for t in d["trajectories"]
        ]
        fields = MarginStats.__dataclass_fields__
        per_label = {k: MarginStats(**{f: v[f] for f in fields}) for k, v in d["per_label"].items()}
        return cls(per_label, trajs, {k: v for k, v in d.items() if k not in ("per_label", "trajectories")})

    def to_dict(self) -> dict[str, Any]:
        """The ``margin --json`` document (../shared/CLI.md)."""
        return {
            "per_label": {k: v.to_dict() for k, v in self.per_label.items()},
            "trajectories": [t.to_dict() for t in self.trajectories],
            **self.extra,
        }
