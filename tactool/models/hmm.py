"""One GMM-HMM per label: the face paper's classifier (Sommer & Billard, Sec. III-B).

Each label's model is a fully connected continuous HMM with ``n_states`` states whose output
is a mixture of ``n_mix`` full-covariance Gaussians over the D feature channels (D = 2: the
slopes d x̃ / dz of the index and middle fingers, Eq. 3). States are initialised by K-means,
parameters estimated by Baum-Welch (EM). The paper's choice, 7 states × 2 Gaussians with the
same number of states for every face, is the default.

The EM itself lives behind :class:`HMMEngine`, so that another implementation can replace
hmmlearn without touching the classifier, persistence or Algorithm 1. Only ``hmmlearn`` exists
today; ``fast`` is accepted by name and refused with a clear error (later work).

Degenerate fits never crash a run (a covariance that is not positive-definite, an EM that
fails or does not converge, too few samples for K-means): covariances are floored, a failed
fit is retried with another seed and a larger floor, and as a last resort the label gets a
one-Gaussian "background" model with the right shapes. Every such event is counted in
:attr:`GMMHMMClassModel.degenerate` and logged (never printed).
"""

from __future__ import annotations

import logging
import warnings
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from tactool.errors import ModelError
from tactool.models.base import PerClassClassifier

log = logging.getLogger(__name__)
# hmmlearn logs "Model is not converging" at WARNING with no handler of its own, which Python
# would print on stderr; tactool counts non-convergence instead (and the CLI owns stderr).
logging.getLogger("hmmlearn").addHandler(logging.NullHandler())

#: Kinds of degenerate event counted by the fit (keys of the counts dictionaries).
DEGENERATE_KINDS = ("retried", "floored", "repaired_transitions", "not_converged", "too_few_samples", "fallback")

#: Retries of a failed fit before the background fallback (each with a new seed and 10× the floor).
MAX_RETRIES = 3


@dataclass
class GMMHMMParams:
    """Parameters M = {π, A, weights, μ, Σ} of one GMM-HMM (face paper Sec. III-B).

    Shapes: ``startprob`` (S,), ``transmat`` (S, S) rows sum to 1, ``weights`` (S, M) rows sum
    to 1, ``means`` (S, M, D), ``covars`` (S, M, D, D) symmetric positive-definite.
    """

    startprob: np.ndarray
    transmat: np.ndarray
    weights: np.ndarray
    means: np.ndarray
    covars: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int]:
        """(n_states S, n_mix M, n_features D)."""
        return self.means.shape  # type: ignore[return-value]

    def to_state(self) -> dict[str, Any]:
        return {k: getattr(self, k).tolist() for k in ("startprob", "transmat", "weights", "means", "covars")}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> "GMMHMMParams":
        try:
            return cls(**{k: np.asarray(state[k], dtype=np.float64)
                          for k in ("startprob", "transmat", "weights", "means", "covars")})  # fmt: skip
        except KeyError as exc:
            raise ModelError(f"HMM parameters lack {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise ModelError(f"HMM parameters are not numeric arrays: {exc}") from None


def validate_params(p: GMMHMMParams, n_states: int | None = None, n_mix: int | None = None, atol: float = 1e-6) -> None:
    """Raise ModelError naming the first problem: shapes, finiteness, sums to 1, positive-definite Σ."""
    if p.means.ndim != 3:
        raise ModelError(f"means must be (states, mix, features), got shape {p.means.shape}")
    S, M, D = p.means.shape
    if n_states is not None and S != n_states:
        raise ModelError(f"model has {S} states, its parameters say {n_states}")
    if n_mix is not None and M != n_mix:
        raise ModelError(f"model has {M} mixture components, its parameters say {n_mix}")
    expected = {"startprob": (S,), "transmat": (S, S), "weights": (S, M), "means": (S, M, D), "covars": (S, M, D, D)}
    for name, shape in expected.items():
        a = getattr(p, name)
        if a.shape != shape:
            raise ModelError(f"{name} has shape {a.shape}, expected {shape}")
        if not np.all(np.isfinite(a)):
            raise ModelError(f"{name} holds NaN or inf")
    for name, a in (("startprob", p.startprob[None, :]), ("transmat", p.transmat), ("weights", p.weights)):
        if np.any(a < 0):
            raise ModelError(f"{name} holds negative probabilities")
        sums = a.sum(axis=-1)
        bad = np.flatnonzero(np.abs(sums - 1) > atol)
        if bad.size:
            raise ModelError(f"{name} row {int(bad[0])} sums to {sums[bad[0]]:.6g}, not 1")
    for s in range(S):
        for m in range(M):
            c = p.covars[s, m]
            if not np.allclose(c, c.T, atol=1e-9, rtol=1e-6):
                raise ModelError(f"covariance of state {s}, component {m} is not symmetric")
            try:
                np.linalg.cholesky(c)
            except np.linalg.LinAlgError:
                raise ModelError(f"covariance of state {s}, component {m} is not positive-definite") from None


@dataclass
class FitResult:
    params: GMMHMMParams
    train_loglik: float  # log-likelihood of the training sequences under the fitted model
    converged: bool


class HMMEngine(Protocol):
    """What an EM implementation provides. ``sequences`` are (T_n, D) arrays."""

    name: str

    def fit(self, sequences: Sequence[np.ndarray], *, n_states: int, n_mix: int, seed: int,
            min_covar: float, n_iter: int, tol: float) -> FitResult: ...  # fmt: skip

    def score(self, params: GMMHMMParams, X: np.ndarray) -> float: ...


def _one_thread() -> Any:
    """Native thread pools limited to 1 during a fit: K-means' OpenMP threads on ~1000 samples
    cost more in contention than they gain (5× slower measured on a loaded 2-core machine)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


class HmmlearnEngine:
    """hmmlearn's GMMHMM: full covariance, K-means initialisation (its ``_init``), Baum-Welch."""

    name = "hmmlearn"

    def _model(self, n_states: int, n_mix: int, seed: int, min_covar: float, n_iter: int, tol: float) -> Any:
        from hmmlearn.hmm import GMMHMM

        return GMMHMM(n_components=n_states, n_mix=n_mix, covariance_type="full", min_covar=min_covar,
                      n_iter=n_iter, tol=tol, random_state=seed, init_params="stmcw", params="stmcw")  # fmt: skip

    def fit(self, sequences: Sequence[np.ndarray], *, n_states: int, n_mix: int, seed: int,
            min_covar: float, n_iter: int, tol: float) -> FitResult:  # fmt: skip
        X = np.concatenate(sequences)  # (sum T_n, D)
        lengths = [len(s) for s in sequences]
        model = self._model(n_states, n_mix, seed, min_covar, n_iter, tol)
        # hmmlearn's K-means init falls back to the global np.random for a near-empty cluster;
        # seed it too, so that the same seed gives the same model.
        np.random.seed(seed % 2**32)
        with warnings.catch_warnings(), _one_thread():
            warnings.simplefilter("ignore")  # sklearn/hmmlearn chatter; problems are counted instead
            model.fit(X, lengths)
            params = GMMHMMParams(model.startprob_.copy(), model.transmat_.copy(), model.weights_.copy(),
                                  model.means_.copy(), model.covars_.copy())  # fmt: skip
            try:
                train = float(model.score(X, lengths))
            except (ValueError, np.linalg.LinAlgError):
                train = float("-inf")
        return FitResult(params, train, bool(model.monitor_.converged))

    def score(self, params: GMMHMMParams, X: np.ndarray) -> float:
        S, M, _ = params.shape
        model = self._model(S, M, 0, 1e-3, 1, 0.0)
        model.n_features = params.means.shape[2]
        model.startprob_, model.transmat_ = params.startprob, params.transmat
        model.weights_, model.means_, model.covars_ = params.weights, params.means, params.covars
        return float(model.score(np.asarray(X, dtype=np.float64)))


ENGINES: dict[str, type] = {"hmmlearn": HmmlearnEngine}
#: Names accepted by --engine; those not in ENGINES are planned and refused with a clear error.
ENGINE_CHOICES = ("hmmlearn", "fast")


def get_engine(name: str) -> HMMEngine:
    if name in ENGINES:
        return ENGINES[name]()
    if name in ENGINE_CHOICES:
        raise ModelError(f"engine {name!r} is not available yet; use --engine hmmlearn")
    raise ModelError(f"unknown engine {name!r}; choose one of {', '.join(ENGINE_CHOICES)}")


def _floor_covars(covars: np.ndarray, floor: float) -> tuple[np.ndarray, int]:
    """Symmetrise and clip eigenvalues to ``floor``; returns the covariances and how many changed."""
    out = covars.copy()
    changed = 0
    S, M = covars.shape[:2]
    for s in range(S):
        for m in range(M):
            c = 0.5 * (out[s, m] + out[s, m].T)
            w, v = np.linalg.eigh(c)
            # hmmlearn adds min_covar itself; allow its rounding before calling it a floor event
            if np.all(np.isfinite(w)) and w.min() >= floor * (1 - 1e-6):
                out[s, m] = c
                continue
            w = np.where(np.isfinite(w), np.maximum(w, floor), floor)
            out[s, m] = (v * w) @ v.T if np.all(np.isfinite(v)) else np.eye(c.shape[0]) * floor
            changed += 1
    return out, changed


def _repair_rows(a: np.ndarray) -> tuple[np.ndarray, int]:
    """Rows that are not probability vectors (an unvisited state) become uniform."""
    a = np.where(np.isfinite(a) & (a >= 0), a, 0.0)
    sums = a.sum(axis=-1, keepdims=True)
    bad = (np.abs(sums - 1) > 1e-8).ravel()
    a = np.where(sums > 0, a / np.where(sums > 0, sums, 1), 1.0 / a.shape[-1])
    return a, int(bad.sum())


def background_params(sequences: Sequence[np.ndarray], n_states: int, n_mix: int, floor: float) -> GMMHMMParams:
    """The last-resort model: every state and component is the data's own Gaussian."""
    X = np.concatenate(sequences)
    D = X.shape[1]
    mean = X.mean(axis=0) if len(X) else np.zeros(D)
    cov = np.cov(X.T).reshape(D, D) if len(X) > 1 else np.eye(D)
    cov, _ = _floor_covars(np.nan_to_num(cov)[None, None] + floor * np.eye(D), floor)
    return GMMHMMParams(
        startprob=np.full(n_states, 1 / n_states),
        transmat=np.full((n_states, n_states), 1 / n_states),
        weights=np.full((n_states, n_mix), 1 / n_mix),
        means=np.broadcast_to(mean, (n_states, n_mix, D)).copy(),
        covars=np.broadcast_to(cov[0, 0], (n_states, n_mix, D, D)).copy(),
    )


@dataclass
class GMMHMMClassModel:
    """The fitted GMM-HMM of one label (a :class:`tactool.models.base.ClassModel`)."""

    params: GMMHMMParams
    engine: str = "hmmlearn"
    train_loglik: float = float("nan")
    degenerate: dict[str, int] = field(default_factory=dict)

    def score(self, X: np.ndarray) -> float:
        """Log-likelihood of one sequence ``X`` (T, D) by the forward algorithm, natural log."""
        return get_engine(self.engine).score(self.params, X)

    def to_state(self) -> dict[str, Any]:
        return {"engine": self.engine, "train_loglik": self.train_loglik if np.isfinite(self.train_loglik) else None,
                "degenerate": dict(self.degenerate), **self.params.to_state()}  # fmt: skip


class GMMHMMClassifier(PerClassClassifier):
    """One GMM-HMM per label, winner-take-all on log-likelihood (face paper Sec. III-B).

    ``n_states`` and ``n_mix`` are the same for every label (the paper fixes this so that the
    likelihoods of the face models are comparable). ``restarts`` K: fit K models per label
    from different seeds and keep the best training log-likelihood (the remedy the paper's
    Sec. V proposes). ``min_covar`` is the covariance floor (units of the features squared).
    ``n_iter``/``tol``: Baum-Welch runs until the log-likelihood gains less than ``tol`` (hmmlearn's
    default 0.01) or for at most ``n_iter`` iterations; the paper trains to convergence, and
    100 iterations (≈3 s per fit for 10 × 140 × 2 data) is where most fits stop by ``tol``.
    """

    kind: ClassVar[str] = "hmm"

    def __init__(self, n_states: int = 7, n_mix: int = 2, engine: str = "hmmlearn", restarts: int = 1,
                 min_covar: float = 1e-3, n_iter: int = 100, tol: float = 1e-2, seed: int = 0) -> None:  # fmt: skip
        self.n_states = n_states
        self.n_mix = n_mix
        self.engine = engine
        self.restarts = restarts
        self.min_covar = min_covar
        self.n_iter = n_iter
        self.tol = tol
        self.seed = seed

    def fit_class(self, sequences: Sequence[np.ndarray], seed: int) -> GMMHMMClassModel:
        """Fit one label's model from its sequences, each (T_n, D); never raises on degenerate data."""
        if not sequences:
            raise ValueError("fit_class needs at least one sequence")
        engine = get_engine(self.engine)
        counts: Counter[str] = Counter()
        seqs = [np.asarray(s, dtype=np.float64) for s in sequences]
        n_samples = sum(len(s) for s in seqs)
        best: FitResult | None = None
        if n_samples < self.n_states * self.n_mix:
            # K-means cannot place S·M centres on fewer samples.
            counts["too_few_samples"] += 1
            log.warning("%d samples cannot fit %d states × %d Gaussians; using the background model",
                        n_samples, self.n_states, self.n_mix)  # fmt: skip
        else:
            for k, child in enumerate(np.random.SeedSequence(seed).spawn(max(1, self.restarts))):
                result = self._fit_one(engine, seqs, child, counts)
                if result is not None and (best is None or result.train_loglik > best.train_loglik):
                    best = result
                log.debug("restart %d: training log-likelihood %s", k, None if result is None else result.train_loglik)
        if best is None:
            counts["fallback"] += 1
            params = background_params(seqs, self.n_states, self.n_mix, self.min_covar)
            best = FitResult(params, float("nan"), False)
        elif not best.converged:
            counts["not_converged"] += 1
        return GMMHMMClassModel(best.params, self.engine, best.train_loglik, dict(counts))

    def _fit_one(self, engine: HMMEngine, seqs: list[np.ndarray], seeds: np.random.SeedSequence,
                 counts: Counter[str]) -> FitResult | None:  # fmt: skip
        floor = self.min_covar
        for attempt, child in enumerate(seeds.spawn(MAX_RETRIES + 1)):
            seed = int(child.generate_state(1)[0])
            try:
                result = engine.fit(seqs, n_states=self.n_states, n_mix=self.n_mix, seed=seed,
                                    min_covar=floor, n_iter=self.n_iter, tol=self.tol)  # fmt: skip
                p = result.params
                p.covars, floored = _floor_covars(p.covars, floor)
                p.startprob, bad_start = _repair_rows(p.startprob[None, :])
                p.startprob = p.startprob[0]
                p.transmat, bad_rows = _repair_rows(p.transmat)
                p.weights, bad_w = _repair_rows(p.weights)
                if floored:
                    counts["floored"] += floored
                if bad_start or bad_rows or bad_w:
                    counts["repaired_transitions"] += bad_start + bad_rows + bad_w
                if not (np.isfinite(p.means).all() and np.isfinite(result.train_loglik)):
                    raise ValueError("non-finite parameters or training log-likelihood")
                if floored or bad_start or bad_rows or bad_w:
                    result.train_loglik = sum(engine.score(p, s) for s in seqs)
                validate_params(p)
                return result
            except (ValueError, np.linalg.LinAlgError, ModelError) as exc:
                counts["retried"] += 1
                log.info("degenerate fit (attempt %d, floor %g): %s; retrying", attempt, floor, exc)
                floor *= 10
        return None

    @classmethod
    def class_model_from_state(cls, state: dict[str, Any], params: dict[str, Any]) -> GMMHMMClassModel:
        p = GMMHMMParams.from_state(state)
        validate_params(p, params.get("n_states"), params.get("n_mix"))
        engine = state.get("engine", "hmmlearn")
        if engine not in ENGINE_CHOICES:
            raise ModelError(f"unknown engine {engine!r}")
        train = state.get("train_loglik")
        return GMMHMMClassModel(p, engine, float("nan") if train is None else float(train),
                                {k: int(v) for k, v in state.get("degenerate", {}).items()})  # fmt: skip

    def degenerate_counts(self) -> dict[str, int]:
        """Degenerate events summed over the labels' fits."""
        self._check_fitted()
        total: Counter[str] = Counter()
        for m in self.models_.values():
            total.update(m.degenerate)
        return dict(total)
