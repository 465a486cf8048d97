"""The strict-priority step: one linearised update for a stack of levels, batched over frames.

Levels are given highest priority first. Level k has a Jacobian ``J_k`` (B, m_k, n) with ALL the
columns that affect it (not only the ones it recruits), an error ``e_k`` (B, m_k) and a mask
``S_k`` (B, n) of the columns it may move (recruited and not clamped by a joint limit). With
``A_{<k}`` the stacked full Jacobians of every higher level:

    P_k   = projector onto null(A_{<k}[:, S_k]) inside the columns S_k      (exact, undamped)
    Ĵ_k   = J_k[:, S_k] P_k
    Δθ   += Ĵ_k^{+λ_k} (e_k - J_k Δθ)                                      (compensation term)

and last, joint-angle preservation, with the projector P onto null(all levels) inside its
columns: ``Δθ += P α e_p`` restricted to those columns (e_p = θ_orig - θ; the form of
Baerlocher & Boulic, see solver.ik for the choice of α). Each level's update (and the
preservation step) may be scaled down to a largest change per unknown (`max_step`): a scaled
update stays in the same subspace, so the guarantee below is kept.

Why this keeps the strict-priority guarantee, including through joints a higher level does not
recruit: every update of level k lies in null(A_{<k}) exactly (P_k is an orthogonal projector
and the update is in the row space of Ĵ_k = range P_k), and A_{<k} holds the higher levels' full
Jacobians, so to first order no higher level moves, whichever columns level k uses. Baerlocher &
Boulic (2004) accumulate ``P_k = P_{k-1} - Ĵ_k⁺ Ĵ_k`` in the full joint space, which is the same
projector when every level may use every column; with recruiting, the update of level k must lie
both in its recruited columns and in null(A_{<k}), and the intersection is not ``D_k P_{k-1}``,
hence one projector per level from the stacked higher rows restricted to S_k.

The projector is built from a rank-revealing orthonormalisation of the stacked rows (thresholded
Cholesky of the Gram matrix, highest rows first, then one Newton-Schulz step that squares the
remaining orthonormality error, 1e-8 at the very worst and ~1e-16 for well-separated rows)
instead of an SVD: rows whose residual after the earlier
rows is below ``rtol`` times their norm are dropped (never less than ~5e-7: the Gram matrix
knows squared residuals only to eps), the kept rows N are orthonormal, and ``P = I - Nᵀ N`` is an
exact orthogonal projector. Batched SVDs of (B, m, n) stacks cost ~10x more in numpy (LAPACK
per matrix), while this loop runs over the m rows with whole-batch arithmetic, and all levels'
projectors (they depend on the Jacobians only, not on the errors) go through it in one batch.
Dropping dependent rows in priority order keeps the higher ones, which is what a strict
hierarchy wants anyway.

The damped inverse uses the eigen-decomposition of the small ``Ĵ Ĵᵀ`` (m_k × m_k): singular
values below ``rtol`` times the level's own scale count as zero (rank threshold), and damping
follows Maciejewski & Klein: ``λ² = 0`` while the smallest kept singular value σ is above ε, else
``λ² = (1 - (σ/ε)²) λ_max²``. The damped inverse only scales the update; it cannot leave range
P_k, so damping never costs the guarantee above.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# Row-norm floor below which a row counts as absent (inactive constraint: all-zero rows).
_TINY = 1e-300
# Correction steps after the Gram-based orthonormalisation: the error after the first pass is at
# most eps / rtol² (1e-4 for rtol = 1e-6, far less unless rows are nearly dependent), after one
# step its square.
_REORTHONORMALISE = 1
# Gram matrices square singular values: entries below this fraction of the largest are noise.
_GRAM_EPS = 1e3 * np.finfo(float).eps


@dataclass(frozen=True)
class PriorityParams:
    """Numerical parameters of the priority step (lengths in the Jacobian's units).

    `rtol` relative rank threshold (rows / singular values below rtol × scale are dropped);
    `atol` absolute row-norm floor (rows shorter than this are absent); `damping_epsilon` ε and
    `damping_max` λ_max of the Maciejewski-Klein damping; `preservation_gain` α; `max_step` /
    `max_preservation_step` the largest change of one unknown (divided by its `step_scale`) a
    level's update / the preservation step may make (scaled down as a whole beyond).
    """

    rtol: float = 1e-6
    atol: float = 1e-12
    damping_epsilon: float = 0.0
    damping_max: float = 0.0
    preservation_gain: float = 1.0
    max_step: float = np.inf
    max_preservation_step: float = np.inf


@dataclass(frozen=True, eq=False)
class Level:
    """One priority level on B frames: `J` (B, m, n) full Jacobian (every affecting column),
    `e` (B, m) error, `recruited` (n,) or (B, n) bool columns it may move."""

    J: np.ndarray
    e: np.ndarray
    recruited: np.ndarray


def _cholesky_rows(G: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    """W (B, M, M) lower-triangular with W A orthonormal rows (dropped rows zero) for Gram G = A Aᵀ.

    Row i is kept when its squared residual after rows < i exceeds rtol² ||a_i||² and atol².
    """
    B, M, _ = G.shape
    W = np.zeros((B, M, M))
    diag = np.diagonal(G, axis1=1, axis2=2)
    floor = max(atol * atol, _TINY)
    # A squared residual is only known to about eps x the squared norm: never trust less.
    rel2 = max(rtol * rtol, _GRAM_EPS)
    for i in range(M):
        gi = G[:, :, i : i + 1]  # (B, M, 1): a_l . a_i
        w = np.zeros((B, 1, M))
        w[:, 0, i] = 1.0
        d2 = diag[:, i].copy()
        if i:
            Wi = W[:, :i]
            c = Wi @ gi  # (B, i, 1): N_j . a_i for j < i
            d2 -= (c * c).sum(axis=(1, 2))
            w -= c.swapaxes(1, 2) @ Wi
        keep = (d2 > rel2 * diag[:, i]) & (diag[:, i] > floor)
        scale = np.where(keep, 1.0 / np.sqrt(np.where(keep, d2, 1.0)), 0.0)
        W[:, i] = w[:, 0] * scale[:, None]
    return W


def orthonormal_rows(A: np.ndarray, rtol: float = 1e-6, atol: float = 1e-12) -> np.ndarray:
    """N (B, M, n): orthonormal rows spanning the significant row space of A (B, M, n).

    Rows are taken in order; a row whose residual after the earlier ones is below ``rtol`` × its
    norm (or whose norm is below ``atol``) is dropped (a zero row in N). ``I - Nᵀ N`` is then the
    orthogonal projector onto the (rank-thresholded) null space of A.
    """
    if A.shape[1] == 0:
        return A.copy()
    N = _cholesky_rows(A @ A.swapaxes(1, 2), rtol, atol) @ A
    # The Gram route squares the condition number: restore orthonormality with a step of
    # N <- (I - E/2) N, E = N Nᵀ - I on the kept rows (error E -> O(E²); dropped rows stay 0).
    M = N.shape[1]
    for _ in range(_REORTHONORMALISE):
        E = N @ N.swapaxes(1, 2)
        kept = np.diagonal(E, axis1=1, axis2=2) > 0.5
        E[:, np.arange(M), np.arange(M)] -= kept
        N = N - 0.5 * (E @ N)
    return N


def project_rows(X: np.ndarray, N: np.ndarray) -> np.ndarray:
    """X (B, m, n) @ (I - Nᵀ N): the rows of X projected onto null(N)."""
    if N.shape[1] == 0:
        return X
    return X - (X @ N.swapaxes(1, 2)) @ N


def _damped_inverse_factors(
    Jh: np.ndarray, scale: np.ndarray, rtol: float, epsilon: float, lam_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvectors U (B, m, m) and coefficients (B, m) with Ĵ^{+λ} = Ĵᵀ U diag(coef) Uᵀ.

    Singular values of Ĵ (B, m, n) at or below rtol × scale (B,) count as zero; damping λ² is
    Maciejewski-Klein's from the smallest kept singular value.
    """
    w, U = np.linalg.eigh(Jh @ Jh.swapaxes(1, 2))
    w = np.maximum(w, 0.0)
    sigma = np.sqrt(w)
    keep = (sigma > (rtol * scale)[:, None]) & (w > _GRAM_EPS * w.max(axis=1, keepdims=True))
    if epsilon > 0.0 and lam_max > 0.0:
        smin = np.where(keep, sigma, np.inf).min(axis=1)
        ratio = np.minimum(smin / epsilon, 1.0)
        lam2 = (lam_max * lam_max) * (1.0 - ratio * ratio)
    else:
        lam2 = np.zeros(w.shape[0])
    coef = np.where(keep, 1.0 / np.where(keep, w + lam2[:, None], 1.0), 0.0)
    return U, coef


def _apply_inverse(Jh: np.ndarray, U: np.ndarray, coef: np.ndarray, r: np.ndarray) -> np.ndarray:
    y = U @ (coef[:, :, None] * (U.swapaxes(1, 2) @ r[:, :, None]))  # (B, m, 1)
    return (Jh.swapaxes(1, 2) @ y)[:, :, 0]


def _limit_step(u: np.ndarray, max_step: float, scale: np.ndarray | None) -> np.ndarray:
    """u (B, n) scaled down (per frame, direction kept) so no |u_i| / scale_i exceeds max_step."""
    if not np.isfinite(max_step):
        return u
    big = np.abs(u if scale is None else u / scale).max(axis=1, initial=0.0)
    return u * np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]


def _mask(recruited: np.ndarray, free: np.ndarray) -> np.ndarray:
    return np.broadcast_to(recruited, free.shape) & free


def prioritized_step(
    levels: Sequence[Level],
    *,
    params: PriorityParams,
    preserve_error: np.ndarray | None = None,
    preserve_mask: np.ndarray | None = None,
    start: np.ndarray | None = None,
    free: np.ndarray | None = None,
    step_scale: np.ndarray | None = None,
    preservation_size: np.ndarray | None = None,
) -> np.ndarray:
    """One strict-priority update Δθ (B, n) for `levels` (highest first).

    `preserve_error` (B, n) is θ_orig − θ for joint-angle preservation over `preserve_mask`
    ((n,) or (B, n) bool; default every column), the lowest level. `start` (B, n) is a fixed
    part of Δθ (columns clamped at a joint limit) and `free` (B, n) bool the columns that may
    still move: a column not free is removed from every level, its fixed motion `start` is seen
    by every level through the compensation term ``e_k - J_k Δθ``.
    """
    if not levels and preserve_error is None:
        raise ValueError("nothing to solve: no level and no preservation")
    ref = levels[0].J if levels else preserve_error[:, None, :]
    B, n = ref.shape[0], ref.shape[-1]
    free = np.ones((B, n), dtype=bool) if free is None else free
    dtheta = np.zeros((B, n)) if start is None else np.array(start, dtype=float)
    masks = [_mask(lv.recruited, free) for lv in levels]
    if preserve_error is not None:
        masks.append(
            _mask(np.ones(n, dtype=bool) if preserve_mask is None else preserve_mask, free)
        )
    # Every projector depends only on the Jacobians and masks, not on the errors: build them all
    # in one batched orthonormalisation (higher rows padded with zeros to a common count).
    rows = [lv.J for lv in levels]
    counts = np.cumsum([0] + [J.shape[1] for J in rows])  # rows above level k: counts[k]
    projected = range(1, len(masks))  # level 0 has nothing above it
    N_of: dict[int, np.ndarray] = {}
    if len(projected):
        M = int(counts[len(masks) - 1])
        A_all = np.concatenate(rows, axis=1)
        A = np.zeros((len(projected), B, M, n))
        for i, k in enumerate(projected):
            A[i, :, : counts[k]] = A_all[:, : counts[k]] * masks[k][:, None, :]
        N = orthonormal_rows(A.reshape(-1, M, n), params.rtol, params.atol).reshape(A.shape)
        N_of = {k: N[i, :, : counts[k]] for i, k in enumerate(projected)}
    if levels:
        # Projected level Jacobians; levels with the same row count share one batched eigh.
        Jh = []
        scale = []
        for k, lv in enumerate(levels):
            Js = lv.J * masks[k][:, None, :]
            scale.append(np.maximum(np.sqrt((Js * Js).sum(axis=(1, 2))), params.atol))
            Jh.append(project_rows(Js, N_of[k]) if k in N_of else Js)
        factors: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for m in sorted({J.shape[1] for J in Jh}):
            ks = [k for k, J in enumerate(Jh) if J.shape[1] == m]
            U, coef = _damped_inverse_factors(
                np.concatenate([Jh[k] for k in ks]),
                np.concatenate([scale[k] for k in ks]),
                params.rtol,
                params.damping_epsilon,
                params.damping_max,
            )
            for i, k in enumerate(ks):
                factors[k] = (U[i * B : (i + 1) * B], coef[i * B : (i + 1) * B])
        for k, lv in enumerate(levels):
            r = lv.e - (lv.J @ dtheta[:, :, None])[:, :, 0]
            u = _apply_inverse(Jh[k], *factors[k], r)
            dtheta = dtheta + _limit_step(u, params.max_step, step_scale)
    if preserve_error is not None:
        k = len(levels)
        d = np.where(masks[k], params.preservation_gain * preserve_error, 0.0)
        if k in N_of:
            Nk = N_of[k]
            d = d - (Nk.swapaxes(1, 2) @ (Nk @ d[:, :, None]))[:, :, 0]
        d = _limit_step(d, params.max_preservation_step, step_scale)
        if preservation_size is not None:
            preservation_size[:] = np.abs(d if step_scale is None else d / step_scale).max(axis=1)
        dtheta = dtheta + d
    return dtheta
