"""One GMM-HMM per label: the face paper's classifier (Sommer & Billard, Sec. III-B).

Each label's model is a fully connected continuous HMM with ``n_states`` states whose output
is a mixture of ``n_mix`` full-covariance Gaussians over the D feature channels (D = 2: the
slopes d x̃ / dz of the index and middle fingers, Eq. 3). States are initialised by K-means,
parameters estimated by Baum-Welch (EM). The paper's choice, 7 states × 2 Gaussians with the
same number of states for every face, is the default.

The EM itself lives behind :class:`HMMEngine`: ``fast`` (the default, :mod:`tactool.models.hmm_fast`,
many models per call) or ``hmmlearn`` (the reference, one model per call). Engines take lists of
fit problems, so Algorithm 1 hands a run's fits (or every run's, restart's and grid cell's) to the
engine at once, and ``--jobs``/``--scheduler`` split that list into a few large pieces.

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
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from tactool.errors import ModelError
from tactool.models.base import PerClassClassifier
from tactool.models.engines import DEFAULT_ENGINE, ENGINE_CHOICES
from tactool.models.hmm_fast import FitProblem

log = logging.getLogger(__name__)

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
        return self.means.shape

    def to_state(self) -> dict[str, Any]:
        return {k: getattr(self, k).tolist() for k in ("startprob", "transmat", "weights", "means", "covars")}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> GMMHMMParams:
        try:
            return cls(
                **{
                    k: np.asarray(state[k], dtype=np.float64)
                    for k in ("startprob", "transmat", "weights", "means", "covars")
                }
            )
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
    converged: bool  # EM stopped because the gain fell below ``tol`` (not at ``n_iter``)
    iterations: int = 0


#: Progress callback: ``advance(n)`` after n more fits are done.
Advance = Callable[[int], None]


class HMMEngine(Protocol):
    """What an EM implementation provides: many fits and many scorings per call.

    ``fit_piece`` returns one result per problem, in order; ``None`` marks a fit that failed
    (a covariance that is not positive-definite, a non-finite log-likelihood), which the
    classifier retries with another seed and a larger floor.
    """

    name: str

    def fit_piece(self, problems: Sequence[FitProblem], advance: Advance | None = None) -> list[FitResult | None]: ...

    def score_piece(self, models: Sequence[GMMHMMParams], groups: Sequence[Sequence[np.ndarray]]) -> list[np.ndarray]:
        """``groups[b]`` scored under ``models[b]``: one (N_b,) array of log-likelihoods per model."""
        ...

    def score(self, params: GMMHMMParams, X: np.ndarray) -> float:
        """Log-likelihood of one sequence ``X`` (T, D) under ``params``, natural log."""
        ...


def one_thread() -> Any:
    """Native thread pools limited to 1 during a fit: K-means' OpenMP threads on ~1000 samples
    cost more in contention than they gain (5× slower measured on a loaded 2-core machine)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1)


@contextmanager
def _global_numpy_seed(seed: int) -> Iterator[None]:
    """hmmlearn's K-means initialisation falls back to numpy's *global* generator for a near-empty
    cluster. Seed it for the call and restore the caller's state afterwards."""
    state = np.random.get_state()
    np.random.seed(seed % 2**32)
    try:
        yield
    finally:
        np.random.set_state(state)


@contextmanager
def _hmmlearn_quiet() -> Iterator[None]:
    """hmmlearn's "not converging" and "null eigenvalue" warnings (loggers hmmlearn.base and
    hmmlearn.hmm) are counted, not printed: their parent's level is raised for the call only."""
    logger = logging.getLogger("hmmlearn")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


class HmmlearnEngine:
    """hmmlearn's GMMHMM: full covariance, K-means initialisation (its ``_init``), Baum-Welch.

    The reference and the oracle of the ``fast`` engine; one hmmlearn call per fit and per score.
    """

    name = "hmmlearn"

    def _model(self, n_states: int, n_mix: int, seed: int, min_covar: float, n_iter: int, tol: float) -> Any:
        from hmmlearn.hmm import GMMHMM

        return GMMHMM(
            n_components=n_states,
            n_mix=n_mix,
            covariance_type="full",
            min_covar=min_covar,
            n_iter=n_iter,
            tol=tol,
            random_state=seed,
            init_params="stmcw",
            params="stmcw",
        )

    def fit_one(self, p: FitProblem) -> FitResult:
        X = np.concatenate(p.sequences)  # (sum T_n, D)
        lengths = [len(s) for s in p.sequences]
        model = self._model(p.n_states, p.n_mix, p.seed, p.min_covar, p.n_iter, p.tol)
        with warnings.catch_warnings(), one_thread(), _global_numpy_seed(p.seed), _hmmlearn_quiet():
            warnings.simplefilter("ignore")  # sklearn/hmmlearn chatter; problems are counted instead
            model.fit(X, lengths)
            params = GMMHMMParams(
                model.startprob_.copy(),
                model.transmat_.copy(),
                model.weights_.copy(),
                model.means_.copy(),
                model.covars_.copy(),
            )
            try:
                train = float(model.score(X, lengths))
            except (ValueError, np.linalg.LinAlgError):
                train = float("-inf")
        h = list(model.monitor_.history)
        return FitResult(params, train, len(h) >= 2 and h[-1] - h[-2] < p.tol, int(model.monitor_.iter))

    def fit_piece(self, problems: Sequence[FitProblem], advance: Advance | None = None) -> list[FitResult | None]:
        out: list[FitResult | None] = []
        for p in problems:
            try:
                out.append(self.fit_one(p))
            except (ValueError, np.linalg.LinAlgError) as exc:
                log.info("hmmlearn fit failed (seed %d): %s", p.seed, exc)
                out.append(None)
            if advance:
                advance(1)
        return out

    def _scorer(self, params: GMMHMMParams) -> Any:
        S, M, _ = params.shape
        model = self._model(S, M, 0, 1e-3, 1, 0.0)
        model.n_features = params.means.shape[2]
        model.startprob_, model.transmat_ = params.startprob, params.transmat
        model.weights_, model.means_, model.covars_ = params.weights, params.means, params.covars
        return model

    def score(self, params: GMMHMMParams, X: np.ndarray) -> float:
        return float(self.score_piece([params], [[X]])[0][0])

    def score_piece(self, models: Sequence[GMMHMMParams], groups: Sequence[Sequence[np.ndarray]]) -> list[np.ndarray]:
        """One hmmlearn model per set of parameters, scoring its group; BLAS on one thread, as
        for the fits (its threads only contend on these small matrices)."""
        out = []
        with one_thread(), _hmmlearn_quiet():
            for params, group in zip(models, groups, strict=True):
                model = self._scorer(params)
                out.append(np.array([float(model.score(np.asarray(x, dtype=np.float64))) for x in group]))
        return out


class FastEngine:
    """The batched engine of :mod:`tactool.models.hmm_fast` (compiled loops when numba is there)."""

    name = "fast"

    def __init__(self, kernel: str | None = None) -> None:
        from tactool.models import hmm_fast

        self.kernel = kernel or hmm_fast.default_kernel()

    def fit_piece(self, problems: Sequence[FitProblem], advance: Advance | None = None) -> list[FitResult | None]:
        from tactool.models import hmm_fast

        out: list[FitResult | None] = [None] * len(problems)
        for group in hmm_fast.shape_groups(problems, self.kernel):
            with one_thread():  # BLAS threads on small matrices only contend (see one_thread)
                fitted = hmm_fast.fit_piece([problems[i] for i in group], kernel=self.kernel, advance=advance)
            for i, r in zip(group, fitted, strict=True):
                ok = r.iterations >= 0 and np.isfinite(r.train_loglik) and np.isfinite(r.means).all()
                params = GMMHMMParams(r.startprob, r.transmat, r.weights, r.means, r.covars)
                out[i] = FitResult(params, r.train_loglik, r.converged, r.iterations) if ok else None
        return out

    def score(self, params: GMMHMMParams, X: np.ndarray) -> float:
        return float(self.score_piece([params], [[X]])[0][0])

    def score_piece(self, models: Sequence[GMMHMMParams], groups: Sequence[Sequence[np.ndarray]]) -> list[np.ndarray]:
        from tactool.models import hmm_fast

        arrays = [(p.startprob, p.transmat, p.weights, p.means, p.covars) for p in models]
        seqs = [[np.asarray(x, dtype=np.float64) for x in g] for g in groups]
        return hmm_fast.score_piece(arrays, seqs, kernel=self.kernel)


ENGINES: dict[str, Callable[[], HMMEngine]] = {"fast": FastEngine, "hmmlearn": HmmlearnEngine}


def get_engine(name: str) -> HMMEngine:
    if name in ENGINES:
        return ENGINES[name]()
    raise ModelError(f"unknown engine {name!r}; choose one of {', '.join(ENGINE_CHOICES)}")


def fit_piece_task(engine: str, problems: Sequence[FitProblem]) -> list[FitResult | None]:
    """One piece of a batch of fits (a worker's job): module-level, so that it can be sent away."""
    return get_engine(engine).fit_piece(problems)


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
    engine: str = DEFAULT_ENGINE
    train_loglik: float = float("nan")
    degenerate: dict[str, int] = field(default_factory=dict)

    def score(self, X: np.ndarray) -> float:
        """Log-likelihood of one sequence ``X`` (T, D) by the forward algorithm, natural log."""
        return get_engine(self.engine).score(self.params, X)

    def to_state(self) -> dict[str, Any]:
        return {
            "engine": self.engine,
            "train_loglik": self.train_loglik if np.isfinite(self.train_loglik) else None,
            "degenerate": dict(self.degenerate),
            **self.params.to_state(),
        }


#: Runs a list of fit problems (in this process, or split over workers), reporting progress to
#: its second argument; see ``fit_classes``.
Runner = Callable[[Sequence[FitProblem], Advance | None], list[FitResult | None]]


def score_models(models: Sequence[Any], groups: Sequence[Sequence[np.ndarray]]) -> list[np.ndarray]:
    """``groups[b]`` scored under ``models[b]``, batched per engine for GMM-HMMs.

    Any other class model (histograms, a user's own) is scored one sequence at a time through
    its ``score``. Returns one (N_b,) array per model.
    """
    out: dict[int, np.ndarray] = {}
    by_engine: dict[str, list[int]] = {}
    for b, m in enumerate(models):
        if isinstance(m, GMMHMMClassModel):
            by_engine.setdefault(m.engine, []).append(b)
        else:
            out[b] = np.array([float(m.score(x)) for x in groups[b]])
    for name, idx in by_engine.items():
        scores = get_engine(name).score_piece([models[b].params for b in idx], [groups[b] for b in idx])
        for b, v in zip(idx, scores, strict=True):
            out[b] = v
    return [out[b] for b in range(len(models))]


class GMMHMMClassifier(PerClassClassifier[GMMHMMClassModel]):
    """One GMM-HMM per label, winner-take-all on log-likelihood (face paper Sec. III-B).

    ``n_states`` and ``n_mix`` are the same for every label (the paper fixes this so that the
    likelihoods of the face models are comparable). ``restarts`` K: fit K models per label
    from different seeds and keep the best training log-likelihood (the remedy the paper's
    Sec. V proposes). ``min_covar`` is the covariance floor (units of the features squared).
    ``n_iter``/``tol``: Baum-Welch runs until the log-likelihood gains less than ``tol`` (hmmlearn's
    default 0.01) or for at most ``n_iter`` iterations; the paper trains to convergence.
    ``engine``: ``"fast"`` (batched, :mod:`tactool.models.hmm_fast`) or ``"hmmlearn"`` (the reference).
    """

    kind: ClassVar[str] = "hmm"

    def __init__(
        self,
        n_states: int = 7,
        n_mix: int = 2,
        engine: str = DEFAULT_ENGINE,
        restarts: int = 1,
        min_covar: float = 1e-3,
        n_iter: int = 100,
        tol: float = 1e-2,
        random_state: int | np.random.Generator | None = 0,
    ) -> None:
        self.n_states = n_states
        self.n_mix = n_mix
        self.engine = engine
        self.restarts = restarts
        self.min_covar = min_covar
        self.n_iter = n_iter
        self.tol = tol
        self.random_state = random_state

    def fit_class(self, sequences: Sequence[np.ndarray], seed: int) -> GMMHMMClassModel:
        """Fit one label's model from its sequences, each (T_n, D); never raises on degenerate data."""
        return self.fit_classes([(sequences, seed)])[0]

    def fit(self, X: Sequence[np.ndarray], y: Sequence[str]) -> GMMHMMClassifier:
        """Fit one model per distinct label, all labels in one batch (seeds as the base class)."""
        if len(X) != len(y):
            raise ValueError(f"{len(X)} sequences but {len(y)} labels")
        labels = sorted(set(y))
        jobs = [
            ([x for x, lab in zip(X, y, strict=True) if lab == label], sd)
            for label, sd in zip(labels, self.label_seeds(labels), strict=True)
        ]
        self.models_ = dict(zip(labels, self.fit_classes(jobs), strict=True))
        self.classes_ = np.array(labels)
        return self

    def fit_classes(
        self,
        jobs: Sequence[tuple[Sequence[np.ndarray], int]],
        runner: Runner | None = None,
        advance: Advance | None = None,
    ) -> list[GMMHMMClassModel]:
        """Fit many label models at once: ``jobs[i]`` is (sequences, seed) of one model.

        This is the batched seam of Algorithm 1: every fit of a run (or of every run, restart and
        grid cell) goes to the engine together. ``runner(problems, advance)`` executes a list of
        problems (default: the engine in this process); ``advance(n)`` reports first attempts done.
        Restart k of job i, attempt a, uses the seed and floor that ``fit_class`` would give it
        alone, so batching changes no result. Failed attempts are retried in a next round with a
        new seed and 10× the floor.
        """
        engine = get_engine(self.engine)
        run: Runner = runner or engine.fit_piece
        seqs = [[np.asarray(s, dtype=np.float64) for s in job[0]] for job in jobs]
        if any(not s for s in seqs):
            raise ValueError("every fit needs at least one sequence")
        counts: list[Counter[str]] = [Counter() for _ in jobs]
        best: list[FitResult | None] = [None] * len(jobs)
        attempt_seeds = [
            [
                [int(c.generate_state(1)[0]) for c in r.spawn(MAX_RETRIES + 1)]
                for r in np.random.SeedSequence(seed).spawn(max(1, self.restarts))
            ]
            for _, seed in jobs
        ]
        pending: list[tuple[int, int]] = []
        for i, s in enumerate(seqs):
            if sum(len(x) for x in s) < self.n_states * self.n_mix:
                # K-means cannot place S·M centres on fewer samples.
                counts[i]["too_few_samples"] += 1
                log.warning(
                    "%d samples cannot fit %d states × %d Gaussians; using the background model",
                    sum(len(x) for x in s),
                    self.n_states,
                    self.n_mix,
                )
            else:
                pending += [(i, r) for r in range(max(1, self.restarts))]
        for attempt in range(MAX_RETRIES + 1):
            if not pending:
                break
            floor = self.min_covar * 10**attempt
            problems = [
                FitProblem(
                    tuple(seqs[i]),
                    self.n_states,
                    self.n_mix,
                    attempt_seeds[i][r][attempt],
                    floor,
                    self.n_iter,
                    self.tol,
                )
                for i, r in pending
            ]
            results = run(problems, advance if attempt == 0 else None)  # progress counts first attempts
            retry = []
            for (i, r), result in zip(pending, results, strict=True):
                accepted = self._accept(engine, seqs[i], result, floor, counts[i])
                if accepted is None:
                    counts[i]["retried"] += 1
                    log.info("degenerate fit (attempt %d, floor %g); retrying", attempt, floor)
                    retry.append((i, r))
                elif best[i] is None or accepted.train_loglik > best[i].train_loglik:  # type: ignore[union-attr]
                    best[i] = accepted
            pending = retry
        models = []
        for i, result in enumerate(best):
            if result is None:
                counts[i]["fallback"] += 1
                background = background_params(seqs[i], self.n_states, self.n_mix, self.min_covar)
                result = FitResult(background, float("nan"), False)
            elif not result.converged:
                counts[i]["not_converged"] += 1
            models.append(GMMHMMClassModel(result.params, self.engine, result.train_loglik, dict(counts[i])))
        return models

    @staticmethod
    def _accept(
        engine: HMMEngine, seqs: list[np.ndarray], result: FitResult | None, floor: float, counts: Counter[str]
    ) -> FitResult | None:
        """Floor, repair and validate one fitted model; None if it is unusable (to be retried)."""
        if result is None:
            return None
        p = result.params
        try:
            p.covars, floored = _floor_covars(p.covars, floor)
            start, bad_start = _repair_rows(p.startprob[None, :])
            p.startprob = start[0]
            p.transmat, bad_rows = _repair_rows(p.transmat)
            p.weights, bad_w = _repair_rows(p.weights)
            if not (np.isfinite(p.means).all() and np.isfinite(result.train_loglik)):
                raise ValueError("non-finite parameters or training log-likelihood")
            if floored:
                counts["floored"] += floored
            if bad_start or bad_rows or bad_w:
                counts["repaired_transitions"] += bad_start + bad_rows + bad_w
            if floored or bad_start or bad_rows or bad_w:
                result.train_loglik = float(engine.score_piece([p], [seqs])[0].sum())
            validate_params(p)
        except (ValueError, np.linalg.LinAlgError, ModelError) as exc:
            log.info("unusable fit: %s", exc)
            return None
        return result

    def loglik(self, X: Sequence[np.ndarray]) -> np.ndarray:
        """Log-likelihood of each sequence under each label's model: (n, n_classes), one batched
        engine call per label."""
        self._check_fitted()
        models = [self.models_[lab] for lab in self.labels_]
        scores = score_models(models, [list(X)] * len(models))
        return np.stack(scores, axis=1).reshape(len(X), len(models))

    @classmethod
    def class_model_from_state(cls, state: dict[str, Any], params: dict[str, Any]) -> GMMHMMClassModel:
        p = GMMHMMParams.from_state(state)
        validate_params(p, params.get("n_states"), params.get("n_mix"))
        engine = state.get("engine", "hmmlearn")
        if engine not in ENGINE_CHOICES:
            raise ModelError(f"unknown engine {engine!r}")
        train = state.get("train_loglik")
        return GMMHMMClassModel(
            p,
            engine,
            float("nan") if train is None else float(train),
            {k: int(v) for k, v in state.get("degenerate", {}).items()},
        )

    def degenerate_counts(self) -> dict[str, int]:
        """Degenerate events summed over the labels' fits."""
        self._check_fitted()
        total: Counter[str] = Counter()
        for m in self.models_.values():
            total.update(m.degenerate)
        return dict(total)
