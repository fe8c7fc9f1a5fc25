"""The ``fast`` engine: many GMM-HMMs fitted and scored in one vectorised numpy pass.

The face paper's protocol is 44 small fits per run (4 full models and 40 leave-one-out models),
each 10 sequences × 140 steps × 2 features. hmmlearn fits them one by one, and its time goes to
per-call overhead, not arithmetic (issue 8 measured 46 ms per EM iteration for well under a
million floating-point operations). This engine stacks B models with the same shape
(S states, M mixture components, D features) along a leading axis and runs every step of
K-means, Baum-Welch and the forward algorithm for all of them at once, in float64.

The model is hmmlearn's ``GMMHMM(covariance_type="full")`` with its initialisation:

* start and transition probabilities drawn from Dirichlet(1/S) with the problem's own generator;
* means from K-means: S clusters over all the data, then M clusters inside each state's cluster
  (greedy k-means++ seeding, Lloyd iterations, the best of ``n_init`` seedings by inertia;
  a cluster with fewer than M points draws its means around the centroid, as hmmlearn does);
* every covariance the data's covariance plus ``min_covar`` · I, uniform mixture weights.

Baum-Welch is exact EM with one deliberate difference from hmmlearn: hmmlearn's covariance update
centres the data on the means from *before* the M-step, Σ_hmmlearn = Σ_exact + (μ_new − μ_old)
(μ_new − μ_old)ᵀ; this engine uses the new means (the exact M-step). The eigenvalues of every
covariance are floored at ``min_covar`` in every M-step, which is the exact maximiser of the
likelihood under that constraint, so the log-likelihood still never decreases. Each model stops by
hmmlearn's rule (the gain of the total log-likelihood below ``tol``, or ``n_iter`` iterations);
a stopped model leaves the batch and no longer changes while the others go on.

Arrays are named by their shapes: B models, N sequences (padded), T steps (padded), S states,
M components, K = S·M, D features. Padding is masked, so models with 9 and 10 sequences, or
sequences of different lengths, share one batch.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)

LOG_2PI = math.log(2 * math.pi)
#: K-means seedings per clustering (hmmlearn/scikit-learn use 10; see docs/results.md, "engine").
KMEANS_N_INIT = 3
KMEANS_MAX_ITER = 100
#: Relative tolerance of K-means on the centre shift (scikit-learn's 1e-4 × mean feature variance).
KMEANS_TOL = 1e-4
#: Largest working array of a piece, in float64 elements (B·N·T·K); bounds memory (~64 MB per array).
PIECE_ELEMENTS = 1 << 23


@dataclass(frozen=True)
class FitProblem:
    """One GMM-HMM to fit: its training sequences (each (T_n, D)) and settings."""

    sequences: tuple[np.ndarray, ...]
    n_states: int
    n_mix: int
    seed: int
    min_covar: float = 1e-3
    n_iter: int = 100
    tol: float = 1e-2

    @property
    def shape_key(self) -> tuple[int, int, int]:
        return self.n_states, self.n_mix, int(self.sequences[0].shape[1])

    @property
    def size(self) -> int:
        """Working elements of this problem in a batch: samples × states × components."""
        return sum(len(s) for s in self.sequences) * self.n_states * self.n_mix


#: One model's parameters (π, A, w, μ, Σ), or the same stacked over a batch.
ModelArrays = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass
class FitArrays:
    """A fitted model as arrays (shapes as :class:`tactool.models.hmm.GMMHMMParams`)."""

    startprob: np.ndarray  # (S,)
    transmat: np.ndarray  # (S, S)
    weights: np.ndarray  # (S, M)
    means: np.ndarray  # (S, M, D)
    covars: np.ndarray  # (S, M, D, D)
    train_loglik: float  # of the training sequences under the returned parameters
    converged: bool  # stopped by ``tol`` (not by ``n_iter``)
    iterations: int
    history: list[float]  # total log-likelihood before each M-step
    floored: int  # covariances whose eigenvalues the last M-step raised to min_covar


# -- padding --------------------------------------------------------------------------------


def pad(groups: Sequence[Sequence[np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Stack B groups of sequences into ``X`` (B, N, T, D) and ``valid`` (B, N, T), zero-padded."""
    B = len(groups)
    N = max(len(g) for g in groups)
    T = max(len(s) for g in groups for s in g)
    D = int(groups[0][0].shape[1])
    X = np.zeros((B, N, T, D))
    valid = np.zeros((B, N, T), dtype=bool)
    for b, g in enumerate(groups):
        for n, s in enumerate(g):
            X[b, n, : len(s)] = s
            valid[b, n, : len(s)] = True
    return X, valid


# -- Gaussian pieces ------------------------------------------------------------------------


def _sym(c: np.ndarray) -> np.ndarray:
    out: np.ndarray = 0.5 * (c + np.swapaxes(c, -1, -2))
    return out


def floor_eigenvalues(covars: np.ndarray, floor: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Symmetrise (..., D, D) covariances and raise eigenvalues below ``floor`` to it.

    ``floor`` broadcasts against the leading axes. Returns the covariances and a boolean mask
    (...) of those changed. Raising eigenvalues to a floor is the constrained maximum-likelihood
    covariance, so it keeps EM monotone.
    """
    c = _sym(covars)
    floor = np.broadcast_to(np.asarray(floor, dtype=np.float64), c.shape[:-2])
    D = c.shape[-1]
    finite = np.isfinite(c).all(axis=(-1, -2))
    if D == 2:  # closed form: most calls, and much cheaper than LAPACK per 2 × 2 matrix
        a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
        with np.errstate(invalid="ignore"):
            lo = 0.5 * (a + d) - np.sqrt(0.25 * (a - d) ** 2 + b * b)
    else:
        lo = np.full(c.shape[:-2], -np.inf)
        lo[finite] = np.linalg.eigvalsh(c[finite])[..., 0]
    bad = ~finite | ~(lo >= floor * (1 - 1e-9))
    if bad.any():
        cb = np.where(finite[bad][:, None, None], c[bad], 0.0)
        w, v = np.linalg.eigh(cb)
        w = np.maximum(w, floor[bad][:, None])
        c[bad] = (v * w[:, None, :]) @ np.swapaxes(v, -1, -2)
    return c, bad


def _outer_flat(X: np.ndarray) -> np.ndarray:
    """(..., D) → (..., D·D): x xᵀ flattened, for quadratic forms by matrix products."""
    out: np.ndarray = (X[..., :, None] * X[..., None, :]).reshape(*X.shape[:-1], -1)
    return out


def log_gaussians(Xf: np.ndarray, XXf: np.ndarray, means: np.ndarray, covars: np.ndarray) -> np.ndarray:
    """log N(x | μ_k, Σ_k) for every point and component.

    ``Xf`` (B, P, D) points, ``XXf`` (B, P, D·D) their outer products, ``means`` (B, K, D),
    ``covars`` (B, K, D, D) positive-definite. Returns (B, P, K). The quadratic form
    (x − μ)ᵀ Σ⁻¹ (x − μ) = vec(xxᵀ)·vec(Σ⁻¹) − 2 xᵀ Σ⁻¹ μ + μᵀ Σ⁻¹ μ is two batched matrix products.
    """
    B, K, D = means.shape
    prec = np.linalg.inv(covars)  # (B, K, D, D)
    prec = _sym(prec)
    _, logdet = np.linalg.slogdet(covars)  # (B, K)
    Pmu = np.einsum("bkde,bke->bkd", prec, means)  # (B, K, D)
    const = np.einsum("bkd,bkd->bk", Pmu, means) + logdet + D * LOG_2PI  # (B, K)
    quad = XXf @ prec.reshape(B, K, D * D).transpose(0, 2, 1)  # (B, P, K)
    quad -= 2.0 * (Xf @ Pmu.transpose(0, 2, 1))
    quad += const[:, None, :]
    out: np.ndarray = -0.5 * quad
    return out


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out: np.ndarray = np.log(np.sum(np.exp(a - m), axis=axis)) + np.squeeze(m, axis=axis)
    return out


# -- forward-backward -----------------------------------------------------------------------


def forward(
    logB: np.ndarray, valid: np.ndarray, startprob: np.ndarray, transmat: np.ndarray, keep: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
    """Scaled forward pass.

    ``logB`` (B, N, T, S) log emission densities, ``valid`` (B, N, T), ``startprob`` (B, S),
    ``transmat`` (B, S, S). Returns the per-sequence log-likelihood (B, N), the scaled emissions
    ``e`` (B, N, T, S) = exp(logB − max_s logB), the scaled forward variables α̂ (B, N, T, S) when
    ``keep`` (normalised to sum 1 at each step), and the scale factors ``c`` (B, N, T).
    Padded steps carry α̂ over unchanged with c = 1.
    """
    B, N, T, S = logB.shape
    shift = np.max(logB, axis=-1)  # (B, N, T)
    shift = np.where(np.isfinite(shift), shift, 0.0)
    e = np.exp(logB - shift[..., None])
    c = np.ones((B, N, T))
    alphas: np.ndarray | None = np.empty((B, N, T, S)) if keep else None
    with np.errstate(invalid="ignore", divide="ignore"):
        a = startprob[:, None, :] * e[:, :, 0]
        c0 = a.sum(-1)
        v0 = valid[:, :, 0]
        c[:, :, 0] = np.where(v0, c0, 1.0)
        a = np.where(v0[..., None], a / c0[..., None], startprob[:, None, :])
        if alphas is not None:
            alphas[:, :, 0] = a
        for t in range(1, T):
            nxt = np.matmul(a, transmat)
            nxt *= e[:, :, t]
            ct = nxt.sum(-1)
            nxt /= ct[..., None]
            vt = valid[:, :, t]
            if vt.all():
                a = nxt
                c[:, :, t] = ct
            else:
                a = np.where(vt[..., None], nxt, a)
                c[:, :, t] = np.where(vt, ct, 1.0)
            if alphas is not None:
                alphas[:, :, t] = a
        loglik = np.where(valid, np.log(c) + shift, 0.0).sum(-1)  # (B, N)
    return loglik, e, alphas, c


def backward_stats(
    e: np.ndarray, c: np.ndarray, alphas: np.ndarray, valid: np.ndarray, transmat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Scaled backward pass; returns the state posteriors γ (B, N, T, S) (zero on padding) and
    the expected transition counts Σ_t ξ_t (B, S, S)."""
    B, N, T, S = e.shape
    beta = np.ones((B, N, S))
    r = np.zeros((B, N, T, S))  # e_{t} β̂_{t} / c_{t}, the factor ξ needs at t (for t ≥ 1)
    gamma = np.empty((B, N, T, S))
    gamma[:, :, T - 1] = alphas[:, :, T - 1]
    At = np.swapaxes(transmat, -1, -2)
    with np.errstate(invalid="ignore", divide="ignore"):
        for t in range(T - 2, -1, -1):
            vt1 = valid[:, :, t + 1]
            rt = e[:, :, t + 1] * beta / c[:, :, t + 1, None]
            rt = np.where(vt1[..., None], rt, 0.0)
            r[:, :, t + 1] = rt
            nb = np.matmul(rt, At)
            beta = np.where(vt1[..., None], nb, 1.0)
            gamma[:, :, t] = alphas[:, :, t] * beta
    gamma *= valid[..., None]
    # Σ_t α̂_t[i] A[i, j] r_{t+1}[j]: one matrix product per model over all (sequence, step) pairs
    xi = np.matmul(alphas[:, :, :-1].reshape(B, -1, S).transpose(0, 2, 1), r[:, :, 1:].reshape(B, -1, S))
    xi *= transmat
    return gamma, xi


# -- K-means --------------------------------------------------------------------------------


def _sq_dist(X: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Squared distances (B, P, k) of points (B, P, D) to centres (B, k, D), as Σ_d (x_d − c_d)²."""
    out: np.ndarray = ((X[:, :, None, :] - centres[:, None, :, :]) ** 2).sum(-1)
    return out


def kmeans(
    X: np.ndarray,
    w: np.ndarray,
    k: int,
    u: np.ndarray,
    tol: np.ndarray,
    kernel: str = "numpy",
    max_iter: int = KMEANS_MAX_ITER,
) -> tuple[np.ndarray, np.ndarray]:
    """Batched K-means: greedy k-means++ seeding, Lloyd iterations, best seeding by inertia.

    ``X`` (B, P, D) points, ``w`` (B, P) 1 for a real point and 0 for padding (each problem needs
    at least ``k`` real points), ``u`` (B, I, k, L) uniforms in [0, 1) that drive the seeding of I
    restarts with L candidates per centre, ``tol`` (B,) absolute tolerance on the squared centre
    shift (each problem stops on its own). Returns centres (B, k, D) and labels (B, P) (−1 on
    padding). ``kernel="numba"`` runs it compiled, one problem at a time (``kmeans_one``).
    """
    B, P, D = X.shape
    if kernel == "numba":
        from tactool.models import _hmm_kernels as K

        out = [K.kmeans_one(X[b], w[b], k, u[b], float(tol[b]), max_iter) for b in range(B)]
        return np.stack([c for c, _ in out]), np.stack([lab for _, lab in out])
    _, I, _, L = u.shape  # noqa: E741 - I restarts, as in the docstring's shapes
    x2 = np.einsum("bpd,bpd->bp", X, X)  # (B, P)
    best_c = np.zeros((B, k, D))
    best_in = np.full(B, np.inf)
    for i in range(I):
        centres = _seed(X, w, x2, k, u[:, i])
        inertia = _lloyd_numpy(X, w, centres, tol, max_iter)
        better = inertia < best_in
        best_in = np.where(better, inertia, best_in)
        best_c[better] = centres[better]
    labels = np.where(w > 0, np.argmin(_sq_dist(X, best_c), axis=-1), -1)
    return best_c, labels


def _lloyd_numpy(X: np.ndarray, w: np.ndarray, centres: np.ndarray, tol: np.ndarray, max_iter: int) -> np.ndarray:
    """Lloyd iterations on ``centres`` (B, k, D) in place, each problem stopping on its own; inertia (B,)."""
    B, P, D = X.shape
    k = centres.shape[1]
    active = np.ones(B, dtype=bool)
    for _ in range(max_iter):
        lab = np.argmin(_sq_dist(X, centres), axis=-1)  # (B, P)
        onehot = (lab[..., None] == np.arange(k)) * w[..., None]  # (B, P, k)
        cnt = onehot.sum(1)  # (B, k)
        new = np.where(cnt[..., None] > 0, (onehot.transpose(0, 2, 1) @ X) / np.maximum(cnt, 1)[..., None], centres)
        new = np.where(active[:, None, None], new, centres)
        shift = ((new - centres) ** 2).sum((1, 2))
        centres[:] = new
        active &= shift > tol
        if not active.any():
            break
    inertia: np.ndarray = (_sq_dist(X, centres).min(-1) * w).sum(-1)
    return inertia


def _sample(weights: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Indices drawn with probability ∝ ``weights`` (B, P), one per uniform in ``u`` (B, L)."""
    cdf = np.cumsum(weights, axis=-1)
    target = u * cdf[:, -1:]
    idx = (cdf[:, None, :] <= target[..., None]).sum(-1)
    out: np.ndarray = np.minimum(idx, weights.shape[1] - 1)
    return out


def _seed(X: np.ndarray, w: np.ndarray, x2: np.ndarray, k: int, u: np.ndarray) -> np.ndarray:
    """Greedy k-means++ (scikit-learn's scheme): each new centre is the best of L candidates drawn
    ∝ squared distance, judged by the potential it leaves. ``u`` (B, k, L)."""
    B, P, D = X.shape
    ar = np.arange(B)
    first = _sample(w, u[:, 0, :1])[:, 0]
    centres = np.zeros((B, k, D))
    centres[:, 0] = X[ar, first]
    closest = np.maximum(x2 - 2 * np.einsum("bpd,bd->bp", X, centres[:, 0]) + x2[ar, first][:, None], 0) * w
    for j in range(1, k):
        cand = _sample(closest, u[:, j])  # (B, L)
        cx = X[ar[:, None], cand]  # (B, L, D)
        d = np.maximum(x2[:, None, :] - 2 * np.einsum("bpd,bld->blp", X, cx) + x2[ar[:, None], cand][..., None], 0)
        pot_all = np.minimum(closest[:, None, :], d * w[:, None, :])  # (B, L, P)
        best = np.argmin(pot_all.sum(-1), axis=-1)  # (B,)
        centres[:, j] = cx[ar, best]
        closest = pot_all[ar, best]
    return centres


# -- initialisation -------------------------------------------------------------------------


def _local_trials(k: int) -> int:
    return 2 + int(math.log(k)) if k > 1 else 1


def initialise(
    problems: Sequence[FitProblem], X: np.ndarray, valid: np.ndarray, n_init: int, kernel: str = "numpy"
) -> ModelArrays:
    """hmmlearn's GMMHMM initialisation for every problem; returns (π, A, w, μ, Σ) stacked."""
    B, N, T, D = X.shape
    S, M = problems[0].n_states, problems[0].n_mix
    rngs = [np.random.default_rng(p.seed) for p in problems]
    startprob = np.stack([r.dirichlet(np.full(S, 1.0 / S)) for r in rngs])
    transmat = np.stack([r.dirichlet(np.full(S, 1.0 / S), size=S) for r in rngs])
    Xf = X.reshape(B, N * T, D)
    wf = valid.reshape(B, N * T).astype(np.float64)
    n = wf.sum(-1)  # (B,)
    mean = (Xf * wf[..., None]).sum(1) / n[:, None]
    dev = (Xf - mean[:, None]) * wf[..., None]
    cov = dev.transpose(0, 2, 1) @ dev / np.maximum(n - 1, 1)[:, None, None]  # np.cov (ddof 1)
    var = np.einsum("bdd->b", cov) / D
    # Main clustering: S states over all the data.
    L = _local_trials(S)
    u = np.stack([r.random((n_init, S, L)) for r in rngs])
    centres, labels = kmeans(Xf, wf, S, u, KMEANS_TOL * var, kernel)
    main_centroid = centres.mean(1)  # (B, D)
    # Nested clustering: M components inside each state's cluster, points packed per cluster.
    counts = np.stack([(labels == s).sum(-1) for s in range(S)], axis=1)  # (B, S)
    Pmax = max(int(counts.max()), 1)
    order = np.argsort(np.where(labels < 0, S, labels), axis=-1, kind="stable")  # (B, P)
    starts = np.concatenate([np.zeros((B, 1), dtype=int), np.cumsum(counts, axis=1)[:, :-1]], axis=1)
    j = np.arange(Pmax)
    pos = np.minimum(starts[..., None] + j, N * T - 1)  # (B, S, Pmax)
    take = order[np.arange(B)[:, None, None], pos]
    Xs = Xf[np.arange(B)[:, None, None], take].reshape(B * S, Pmax, D)
    ws = (j < counts[..., None]).reshape(B * S, Pmax).astype(np.float64)
    means = np.empty((B, S, M, D))
    enough = (counts >= M).reshape(-1)
    if M == 1:
        cnt = np.maximum(ws.sum(-1), 1)
        means[:] = ((Xs * ws[..., None]).sum(1) / cnt[:, None]).reshape(B, S, 1, D)
    else:
        L = _local_trials(M)
        u = np.stack([r.random((S, n_init, M, L)) for r in rngs]).reshape(B * S, n_init, M, L)
        ok = np.flatnonzero(enough)
        if ok.size:
            c, _ = kmeans(Xs[ok], ws[ok], M, u[ok], np.repeat(KMEANS_TOL * var, S)[ok], kernel)
            means.reshape(B * S, M, D)[ok] = c
    cv = cov + np.array([p.min_covar for p in problems])[:, None, None] * np.eye(D)
    for flat in np.flatnonzero(~enough):
        b, s = divmod(int(flat), S)
        # hmmlearn: a cluster too small for M components draws them around the main centroid
        means[b, s] = rngs[b].multivariate_normal(main_centroid[b], cv[b], size=M)
    weights = np.full((B, S, M), 1.0 / M)
    covars = np.broadcast_to(cv[:, None, None], (B, S, M, D, D)).copy()
    return startprob, transmat, weights, means, covars


# -- EM -------------------------------------------------------------------------------------


@dataclass
class _Batch:
    """The working arrays of the models still iterating (centred data, as in :func:`fit_piece`)."""

    idx: np.ndarray  # (B,) positions in the piece
    Xf: np.ndarray  # (B, P, D) centred points
    XXf: np.ndarray  # (B, P, D·D)
    valid: np.ndarray  # (B, N, T)
    startprob: np.ndarray
    transmat: np.ndarray
    weights: np.ndarray
    means: np.ndarray
    covars: np.ndarray

    def take(self, keep: np.ndarray) -> _Batch:
        return _Batch(
            *(
                a[keep]
                for a in (
                    self.idx,
                    self.Xf,
                    self.XXf,
                    self.valid,
                    self.startprob,
                    self.transmat,
                    self.weights,
                    self.means,
                    self.covars,
                )
            )
        )


def emissions(
    Xf: np.ndarray, XXf: np.ndarray, weights: np.ndarray, means: np.ndarray, covars: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-state log emission densities (B, P, S) and per-component log densities with weights
    (B, P, S, M)."""
    B, S, M, D = means.shape
    lg = log_gaussians(Xf, XXf, means.reshape(B, S * M, D), covars.reshape(B, S * M, D, D))
    with np.errstate(divide="ignore"):
        lg = lg.reshape(B, -1, S, M) + np.log(weights)[:, None]
    return (lg[..., 0] if M == 1 else _logsumexp(lg, axis=-1)), lg


def e_step(b: _Batch) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Total log-likelihood (B,) and the sufficient statistics of every model in ``b``."""
    B, N, T = b.valid.shape
    S, M = b.weights.shape[1:]
    logB, lg = emissions(b.Xf, b.XXf, b.weights, b.means, b.covars)
    ll, e, alphas, c = forward(logB.reshape(B, N, T, S), b.valid, b.startprob, b.transmat)
    assert alphas is not None  # keep=True
    gamma, xi = backward_stats(e, c, alphas, b.valid, b.transmat)
    gf = gamma.reshape(B, N * T, S)
    with np.errstate(invalid="ignore", under="ignore"):
        post_mix = np.exp(lg - logB[..., None]) if M > 1 else np.ones_like(lg)
    gm = (gf[..., None] * np.nan_to_num(post_mix)).reshape(B, N * T, S * M)  # (B, P, K)
    gmT = gm.transpose(0, 2, 1)
    stats = {
        "start": (gamma[:, :, 0] * b.valid[:, :, 0, None]).sum(1),  # (B, S)
        "trans": xi,  # (B, S, S)
        "post": gf.sum(1),  # (B, S)
        "nk": gm.sum(1),  # (B, K)
        "m1": gmT @ b.Xf,  # (B, K, D)
        "m2": gmT @ b.XXf,  # (B, K, D·D)
    }
    return ll.sum(-1), stats


def _normalise_rows(a: np.ndarray) -> np.ndarray:
    """hmmlearn's ``normalize``: rows that sum to 0 stay 0."""
    s = a.sum(-1, keepdims=True)
    out: np.ndarray = a / np.where(s == 0, 1.0, s)
    return out


def m_step(b: _Batch, stats: dict[str, np.ndarray], floor: np.ndarray) -> np.ndarray:
    """Update ``b`` in place by exact EM; returns the mask (B, S, M) of floored covariances."""
    B, S, M, D = b.means.shape
    b.startprob = _normalise_rows(stats["start"])
    b.transmat = _normalise_rows(stats["trans"])
    nk = stats["nk"].reshape(B, S, M)
    post = stats["post"]
    b.weights = np.where(post[..., None] > 0, nk / np.where(post > 0, post, 1.0)[..., None], b.weights)
    alive = nk > 1e-300
    safe = np.where(alive, nk, 1.0)[..., None]
    mu = stats["m1"].reshape(B, S, M, D) / safe
    second = stats["m2"].reshape(B, S, M, D, D) / safe[..., None]
    cov = second - mu[..., :, None] * mu[..., None, :]
    b.means = np.where(alive[..., None], mu, b.means)
    cov = np.where(alive[..., None, None], cov, b.covars)
    b.covars, floored = floor_eigenvalues(cov, floor[:, None, None])
    return floored


def default_kernel() -> str:
    """``"numba"`` when numba is importable (compiled loops), else ``"numpy"`` (vectorised)."""
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a dependency; the numpy path is tested directly
        return "numpy"
    return "numba"


def fit_piece(
    problems: Sequence[FitProblem],
    n_init: int = KMEANS_N_INIT,
    kernel: str | None = None,
    advance: Callable[[int], None] | None = None,
) -> list[FitArrays]:
    """Fit every problem (all with the same S, M and D) in one batch; results in order.

    ``advance(n)`` is called as n more models are done.
    """
    kernel = kernel or default_kernel()
    S, M, D = problems[0].shape_key
    if any(p.shape_key != (S, M, D) for p in problems):
        raise ValueError("a piece holds problems of one shape (states, components, features)")
    if kernel == "numba":
        fitted = []
        for p in problems:
            fitted.append(_fit_numba(p, n_init))
            if advance:
                advance(1)
        return fitted
    X, valid = pad([p.sequences for p in problems])
    B, N, T, _ = X.shape
    pi, A, w, mu, cov = initialise(problems, X, valid, n_init, kernel)
    # Centre each model's data on its mean: the second moments then lose no precision.
    Xf = X.reshape(B, N * T, D)
    wf = valid.reshape(B, N * T)
    centre = (Xf * wf[..., None]).sum(1) / wf.sum(1)[:, None]  # (B, D)
    Xf = (Xf - centre[:, None]) * wf[..., None]
    mu = mu - centre[:, None, None]
    batch = _Batch(np.arange(B), Xf, _outer_flat(Xf), valid, pi, A, w, mu, cov)
    floor = np.array([p.min_covar for p in problems])
    n_iter = np.array([p.n_iter for p in problems])
    tol = np.array([p.tol for p in problems])
    history: list[list[float]] = [[] for _ in problems]
    out: dict[int, tuple[tuple[np.ndarray, ...], bool, int]] = {}
    none = n_iter <= 0  # no EM at all: the initialisation is the result
    for i in np.flatnonzero(none).tolist():
        out[int(i)] = ((pi[i], A[i], w[i], mu[i], cov[i], np.zeros((S, M), dtype=bool)), False, 0)
    batch = batch.take(~none)
    it = 0
    while len(batch.idx):
        ll, stats = e_step(batch)
        floored = m_step(batch, stats, floor[batch.idx])
        it += 1
        done = np.zeros(len(batch.idx), dtype=bool)
        converged = np.zeros(len(batch.idx), dtype=bool)
        for j, i in enumerate(batch.idx):
            h = history[i]
            h.append(float(ll[j]))
            if not np.isfinite(ll[j]):
                done[j] = True
            elif len(h) >= 2 and h[-1] - h[-2] < tol[i]:
                done[j] = converged[j] = True
            elif it >= n_iter[i]:
                done[j] = True
        for j in np.flatnonzero(done).tolist():
            arrays = (
                batch.startprob[j],
                batch.transmat[j],
                batch.weights[j],
                batch.means[j],
                batch.covars[j],
                floored[j],
            )
            out[int(batch.idx[j])] = (tuple(a.copy() for a in arrays), bool(converged[j]), it)
        if done.any():
            batch = batch.take(~done)
            if advance:
                advance(int(done.sum()))
    # The training log-likelihood of the returned parameters: one more forward pass for all.
    order = sorted(out)
    stacked = (np.stack([out[i][0][k] for i in order]) for k in range(5))
    final = _Batch(np.arange(B), Xf, _outer_flat(Xf), valid, *stacked)
    logB, _ = emissions(final.Xf, final.XXf, final.weights, final.means, final.covars)
    train, _, _, _ = forward(logB.reshape(B, N, T, S), valid, final.startprob, final.transmat, keep=False)
    train = train.sum(-1)
    results = []
    for i in order:
        (sp, tm, wt, mn, cv, fl), conv, iters = out[i]
        results.append(
            FitArrays(sp, tm, wt, mn + centre[i], cv, float(train[i]), conv, iters, history[i], int(fl.sum()))
        )
    return results


def _concat(sequences: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, D) float64 data and int64 (N,) starts and lengths of the sequences."""
    lengths = np.array([len(x) for x in sequences], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return np.ascontiguousarray(np.concatenate(sequences), dtype=np.float64), starts, lengths


def _fit_numba(p: FitProblem, n_init: int) -> FitArrays:
    """One model: initialisation (numpy, this model alone, so that no result depends on what else
    is in the piece), then Baum-Welch in the compiled kernel."""
    from tactool.models import _hmm_kernels as K

    Xp, valid = pad([p.sequences])
    init = initialise([p], Xp, valid, n_init, "numba")
    X, starts, lengths = _concat(p.sequences)
    centre = X.mean(0)
    X = np.ascontiguousarray(X - centre)
    startprob, transmat, weights, means, covars = (np.ascontiguousarray(a[0]) for a in init)
    means = means - centre
    history = np.full(max(p.n_iter, 1), np.nan)
    try:
        iters, converged, floored = K.fit_one(
            X,
            starts,
            lengths,
            startprob,
            transmat,
            weights,
            means,
            covars,
            float(p.min_covar),
            int(p.n_iter),
            float(p.tol),
            history,
        )
    except (ValueError, np.linalg.LinAlgError, ZeroDivisionError) as exc:
        log.info("fit failed (seed %d): %s", p.seed, exc)
        iters, converged, floored = -1, False, 0
    done = iters if iters >= 0 else int(np.sum(np.isfinite(history)))
    train = (
        float(K.score_many(X, starts, lengths, startprob, transmat, weights, means, covars).sum())
        if iters >= 0
        else float("-inf")
    )
    means = means + centre
    return FitArrays(
        startprob,
        transmat,
        weights,
        means,
        covars,
        train,
        bool(converged),
        done if iters >= 0 else -1,
        history[:done].tolist(),
        int(floored),
    )


def shape_groups(problems: Sequence[FitProblem], kernel: str | None = None) -> list[list[int]]:
    """Indices of ``problems`` grouped by (S, M, D), in order; the numpy kernel's groups are also
    cut to at most :data:`PIECE_ELEMENTS` working elements (its memory grows with the batch)."""
    groups: dict[tuple[int, int, int], list[list[int]]] = {}
    for i, p in enumerate(problems):
        chunks = groups.setdefault(p.shape_key, [[]])
        used = sum(problems[j].size for j in chunks[-1])
        if (kernel or default_kernel()) == "numpy" and chunks[-1] and used + p.size > PIECE_ELEMENTS:
            chunks.append([])
        chunks[-1].append(i)
    return [c for chunks in groups.values() for c in chunks]


# -- scoring --------------------------------------------------------------------------------


def score_piece(
    params: Sequence[tuple[np.ndarray, ...]], groups: Sequence[Sequence[np.ndarray]], kernel: str | None = None
) -> list[np.ndarray]:
    """Log-likelihoods by the forward algorithm: ``groups[b]`` scored under ``params[b]``.

    ``params[b]`` is (π, A, w, μ, Σ) of one model; every model has the same (S, M, D). Returns one
    (N_b,) array per model, natural log.
    """
    if (kernel or default_kernel()) == "numba":
        from tactool.models import _hmm_kernels as K

        out = []
        for p, g in zip(params, groups, strict=True):
            X, starts, lengths = _concat(g)
            out.append(K.score_many(X, starts, lengths, *(np.ascontiguousarray(a, dtype=np.float64) for a in p)))
        return out
    X, valid = pad(groups)
    B, N, T, D = X.shape
    pi, A, w, mu, cov = (np.stack([p[k] for p in params]) for k in range(5))
    S = pi.shape[1]
    Xf = X.reshape(B, N * T, D)
    logB, _ = emissions(Xf, _outer_flat(Xf), w, mu, cov)
    ll, _, _, _ = forward(logB.reshape(B, N, T, S), valid, pi, A, keep=False)
    return [ll[b, : len(g)] for b, g in enumerate(groups)]
