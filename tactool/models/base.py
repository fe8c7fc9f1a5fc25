"""The contract every tactool classifier fills: one generative model per label.

Both papers classify by maximum likelihood over per-class models: one GMM-HMM per face
(face paper, Sec. III-B), one set of taxel histograms per class (tap paper, Eq. 1–2). So the
classifier is a dictionary of :class:`ClassModel` fitted independently, and Algorithm 1's
leave-one-out refits one class's model alone. Engines (hmmlearn, a faster one) and emission
models plug in behind :meth:`PerClassClassifier.fit_class`.

Estimator contract (scikit-learn's): ``__init__`` only stores keyword parameters; ``fit``
returns ``self``; fitted state ends in ``_``; scoring an unfitted model raises ModelError.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from typing import Any, ClassVar, Protocol, Self

import numpy as np

from tactool.errors import ModelError


class ClassModel(Protocol):
    """The fitted model of one label."""

    def score(self, X: np.ndarray) -> float:
        """Log-likelihood of one sequence ``X`` (T, D) under this model, natural log."""
        ...

    def to_state(self) -> dict[str, Any]:
        """JSON-serialisable parameters (lists, numbers, strings), enough to rebuild the model."""
        ...


class PerClassClassifier(abc.ABC):
    """Winner-take-all over per-label log-likelihoods."""

    #: Name used by ``--classifier`` and in model files.
    kind: ClassVar[str]

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed

    # -- to implement -------------------------------------------------------------------
    @abc.abstractmethod
    def fit_class(self, sequences: Sequence[np.ndarray], seed: int) -> ClassModel:
        """Fit the model of one label from its sequences, each (T_n, D)."""

    @classmethod
    @abc.abstractmethod
    def class_model_from_state(cls, state: dict[str, Any], params: dict[str, Any]) -> ClassModel:
        """Rebuild and validate one label's model; raise ModelError naming what is wrong."""

    def prepare(self, sequences: Sequence[np.ndarray]) -> None:
        """Set state shared by every label's model from all the training sequences, each (T_n, D).

        Called before :meth:`fit_class` by protocols that fit labels one at a time (Algorithm 1's
        leave-one-out fits in worker processes), with every sequence of that fold's training
        data; :meth:`fit` does the same through this hook. Default: nothing is shared.
        (The histogram classifier's common bin edges are such state.)
        """

    # -- shared -------------------------------------------------------------------------
    def get_params(self) -> dict[str, Any]:
        """Constructor parameters (scikit-learn's ``get_params``)."""
        import inspect

        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {n: getattr(self, n) for n in names}

    def fit(self, sequences: Sequence[np.ndarray], labels: Sequence[str]) -> Self:
        """Fit one model per distinct label. ``sequences[i]`` is (T_i, D) with label ``labels[i]``."""
        if len(sequences) != len(labels):
            raise ValueError(f"{len(sequences)} sequences but {len(labels)} labels")
        self.prepare(sequences)
        self.labels_ = sorted(set(labels))
        rng = np.random.SeedSequence(self.seed)
        seeds = dict(zip(self.labels_, (int(s.generate_state(1)[0]) for s in rng.spawn(len(self.labels_))), strict=True))
        self.models_ = {
            label: self.fit_class([x for x, y in zip(sequences, labels, strict=True) if y == label], seeds[label])
            for label in self.labels_
        }
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "models_"):
            raise ModelError(f"this {type(self).__name__} is not fitted yet; call fit() first")

    def loglik(self, X: np.ndarray) -> dict[str, float]:
        """Log-likelihood of ``X`` (T, D) under each label's model."""
        self._check_fitted()
        return {label: float(m.score(X)) for label, m in self.models_.items()}

    def predict(self, X: np.ndarray) -> str:
        """Eq. (2) of the tap paper / the face paper's winner-take-all: argmax over labels."""
        scores = self.loglik(X)
        return max(scores, key=scores.__getitem__)


def margin(scores: dict[str, float], true_label: str) -> float:
    """Footnote 4 of the face paper: log-likelihood of the true label minus the best other one.

    Positive when the classification is correct.
    """
    others = [v for k, v in scores.items() if k != true_label]
    if true_label not in scores or not others:
        raise ValueError(f"margin needs the true label {true_label!r} and at least one other label")
    return scores[true_label] - max(others)
