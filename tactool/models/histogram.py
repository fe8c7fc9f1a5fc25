"""Histogram naive Bayes over taxel samples: the tap paper's maximum likelihood classifier.

Each class's model holds, for each taxel (channel) d, a histogram of that taxel's training
sample values: ``bins`` equal bins between edges shared by every class and every taxel (the
training data's range, :func:`bin_edges`), with additive (Laplace) smoothing ``alpha`` so
that no bin has probability 0. A value outside the training range counts in the nearest edge bin.

The samples of a tap are taken as conditionally independent, over time and over taxels, so
the log-likelihood of a sequence ``X`` (T, D) is, by Eq. (1) of the tap paper,
``log P(x_1..x_T | C) = Σ_t Σ_d log P(x_td | C)``, and the decision is the argmax over classes,
Eq. (2) (:meth:`PerClassClassifier.predict`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from tactool.errors import ModelError
from tactool.models.base import PerClassClassifier

#: Tolerance on "each taxel's probabilities sum to 1" when a model file is loaded.
SUM_TOLERANCE: float = 1e-6


def bin_edges(sequences: Sequence[np.ndarray], bins: int) -> np.ndarray:
    """Bin edges (D, bins + 1) spanning the training range of ``sequences``, each (T_n, D).

    One range for every taxel, from the lowest to the highest training value of any taxel,
    as the taxels share one sensor scale: a taxel that the stimulus never presses then puts
    its noise into one or two bins for every class, and carries no evidence, instead of
    having its noise resolved into ``bins`` bins whose sparse counts differ between classes
    by chance. The edges are repeated per taxel, so a model file can also hold per-taxel
    edges. All values equal: a range of ±0.5 around the value, so the edges always increase.
    """
    stacked = np.concatenate([np.asarray(x, dtype=np.float64) for x in sequences], axis=0)  # (ΣT, D)
    lo, hi = float(stacked.min()), float(stacked.max())
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    return np.tile(np.linspace(lo, hi, bins + 1), (stacked.shape[1], 1))  # (D, bins + 1)


def bin_index(X: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin of each value of ``X`` (T, D) for per-channel ``edges`` (D, B + 1): ints (T, D) in
    [0, B); values below the first edge or above the last clamp to the edge bins."""
    n_bins = edges.shape[1] - 1
    # Interior edges only: searchsorted then gives 0 for anything below edge 1 and B - 1 above edge B - 1.
    idx = np.empty(X.shape, dtype=np.intp)
    for d in range(X.shape[1]):
        idx[:, d] = np.searchsorted(edges[d, 1:-1], X[:, d], side="right")
    return np.clip(idx, 0, n_bins - 1)


@dataclass
class TaxelHistograms:
    """One class's model: ``edges`` (D, B + 1) and bin probabilities ``prob`` (D, B), each row
    summing to 1 and every entry > 0 (the smoothing sees to that)."""

    edges: np.ndarray
    prob: np.ndarray

    def __post_init__(self) -> None:
        self.log_prob = np.log(self.prob)  # (D, B)

    @property
    def n_channels(self) -> int:
        return int(self.prob.shape[0])

    def sample_loglik(self, X: np.ndarray) -> np.ndarray:
        """``log P(x_t | C) = Σ_d log P(x_td | C)`` for each sample (row) of ``X`` (T, D): (T,)."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.n_channels:
            raise ModelError(f"the model has {self.n_channels} taxels, the data has shape {X.shape}")
        idx = bin_index(X, self.edges)  # (T, D)
        out: np.ndarray = self.log_prob[np.arange(self.n_channels)[None, :], idx].sum(axis=1)
        return out

    def cumulative_loglik(self, X: np.ndarray) -> np.ndarray:
        """Eq. (1) after each sample: ``Σ_{i≤t} log P(x_i | C)``, shape (T,)."""
        return np.cumsum(self.sample_loglik(X))

    def score(self, X: np.ndarray) -> float:
        """Eq. (1) of the tap paper over the whole sequence ``X`` (T, D), natural log."""
        return float(self.sample_loglik(X).sum())

    def to_state(self) -> dict[str, Any]:
        return {"edges": self.edges.tolist(), "prob": self.prob.tolist()}


def _smoothed(counts: np.ndarray, alpha: float) -> np.ndarray:
    """Additive smoothing of ``counts`` (D, B): (n_b + α) / (N + α B) per channel."""
    out: np.ndarray = (counts + alpha) / (counts.sum(axis=1, keepdims=True) + alpha * counts.shape[1])
    return out


class HistogramClassifier(PerClassClassifier[TaxelHistograms]):
    """Histogram naive Bayes (tap paper, Eq. 1–2). ``bins`` per taxel, smoothing ``alpha`` > 0.

    :meth:`prepare` (called by :meth:`fit`, and by protocols that fit classes one at a time) sets
    the bin edges from every class's training data (``edges_``, (D, B + 1)); :meth:`fit_class`
    then bins each class on them, so every class keeps a common binning. Refitting one class
    alone (Algorithm 1's leave-one-out) reuses the edges of the last :meth:`prepare`.
    """

    kind: ClassVar[str] = "histogram"

    def __init__(self, bins: int = 20, alpha: float = 1.0, random_state: int | np.random.Generator | None = 0) -> None:
        self.bins = bins
        self.alpha = alpha
        self.random_state = random_state  # unused (no randomness); kept for the common estimator contract

    def _check_params(self) -> None:
        if not isinstance(self.bins, int | np.integer) or self.bins < 1:
            raise ModelError(f"bins must be a positive integer, got {self.bins!r}")
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            raise ModelError(
                f"alpha (the additive smoothing) must be > 0 so that no likelihood is 0, got {self.alpha!r}"
            )

    def prepare(self, sequences: Sequence[np.ndarray]) -> None:
        """Set the bin edges shared by every class, ``edges_`` (D, B + 1), from all training
        sequences (each (T_n, D)) of this fit or fold."""
        self._check_params()
        if not len(sequences):
            raise ModelError("no training sequences")
        self.edges_ = bin_edges(sequences, int(self.bins))

    def fit_class(self, sequences: Sequence[np.ndarray], seed: int) -> TaxelHistograms:
        """One class's histograms from its sequences, each (T_n, D). ``seed`` is unused: no randomness."""
        self._check_params()
        if not len(sequences):
            raise ModelError("no training sequences for this class")
        X = np.concatenate([np.asarray(x, dtype=np.float64) for x in sequences], axis=0)  # (ΣT, D)
        if not np.all(np.isfinite(X)):
            raise ModelError("non-finite training values")
        edges = getattr(self, "edges_", None)
        if edges is None or edges.shape[0] != X.shape[1]:
            edges = bin_edges(sequences, int(self.bins))
        idx = bin_index(X, edges)  # (ΣT, D)
        counts = np.zeros((X.shape[1], int(self.bins)), dtype=np.float64)
        for d in range(X.shape[1]):
            counts[d] = np.bincount(idx[:, d], minlength=int(self.bins))
        return TaxelHistograms(edges=edges.copy(), prob=_smoothed(counts, float(self.alpha)))

    def cumulative_loglik(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """Per class, Eq. (1) accumulated sample by sample over ``X`` (T, D): arrays (T,).

        The last entry of each equals :meth:`loglik_by_label`. Active perception reads this.
        """
        self._check_fitted()
        return {label: m.cumulative_loglik(X) for label, m in self.models_.items()}

    @classmethod
    def class_model_from_state(cls, state: dict[str, Any], params: dict[str, Any]) -> TaxelHistograms:
        """Rebuild one class's histograms; ModelError names the first thing that is wrong."""
        try:
            edges = np.asarray(state["edges"], dtype=np.float64)
            prob = np.asarray(state["prob"], dtype=np.float64)
        except KeyError as exc:
            raise ModelError(f"histogram state lacks {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ModelError(f"histogram state is not numeric arrays: {exc}") from None
        if prob.ndim != 2 or prob.shape[0] == 0 or prob.shape[1] == 0:
            raise ModelError(f"histogram probabilities must be (taxels, bins), got shape {prob.shape}")
        if edges.shape != (prob.shape[0], prob.shape[1] + 1):
            raise ModelError(f"histogram edges must have shape {(prob.shape[0], prob.shape[1] + 1)}, got {edges.shape}")
        bins = params.get("bins")
        if bins is not None and int(bins) != prob.shape[1]:
            raise ModelError(f"the model says bins={bins} but its histograms have {prob.shape[1]} bins")
        if not (np.all(np.isfinite(edges)) and np.all(np.isfinite(prob))):
            raise ModelError("histogram edges or probabilities are not finite")
        if np.any(np.diff(edges, axis=1) <= 0):
            raise ModelError("histogram edges are not strictly increasing")
        if np.any(prob <= 0):
            raise ModelError("a histogram probability is 0 or negative (smoothing keeps every bin > 0)")
        sums = prob.sum(axis=1)
        worst = int(np.argmax(np.abs(sums - 1.0)))
        if abs(sums[worst] - 1.0) > SUM_TOLERANCE:
            raise ModelError(f"the probabilities of taxel {worst} sum to {sums[worst]:.9g}, not 1")
        return TaxelHistograms(edges=edges, prob=prob)
