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
Baerlocher & Boulic, see solver.ik.solve for the choice of α). Each level's update (and the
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

Everything is computed from the Gram matrices ``G_k = A D_k Aᵀ`` (B, m, m) of all stacked rows A
with each level's column mask D_k (one batched product per class of columns, see
`_masked_grams`); nothing of size (B, m, n) is formed but A itself. A thresholded Cholesky of
each G_k, highest rows first, gives W_k with ``N_k = W_k A_{<k} D_k`` orthonormal. A row whose
residual after the earlier rows is below ``rtol`` times its norm (never less than ~5e-7: a Gram
matrix knows squared residuals only to eps) is dropped, so dependent rows go in priority order,
which a strict hierarchy wants anyway. ``P_k v = v - D_k A_{<k}ᵀ W_kᵀ W_k A_{<k} v`` takes four
matrix-vector products and is applied twice. The Gram route squares the condition number, so
the second application (iterative refinement) brings the result back into null(A_{<k}) to
rounding. Batched SVDs of (B, m, n) stacks cost ~10x more in numpy (LAPACK per matrix). The
first version formed N_k and a Newton-Schulz correction explicitly: 2x the time.

The same Cholesky carried over level k's own rows factors ``Ĵ_k Ĵ_kᵀ`` (the Schur complement
``G_k[R,R] - Cᵀ C``, ``C = W_k G_k[H,R]``). Where it kept every row and certifies the smallest
singular value of Ĵ_k above the damping threshold ε, the rank threshold and 1e-4 of the level's
scale, the update is the undamped ``Ĵ_k⁺ r``. Elsewhere, near a singularity, the damped inverse
uses the eigen-decomposition of ``Ĵ_k Ĵ_kᵀ`` (m_k × m_k). Singular values below ``rtol``
times the level's own scale (or below the Gram matrices' noise) count as zero, and damping
follows Maciejewski & Klein: ``λ² = 0`` while the smallest kept singular value σ is above ε, else
``λ² = (1 - (σ/ε)²) λ_max²``. The inverse only scales the update, and ``P_k`` is applied to it
last, so neither damping nor the shortcut can cost the guarantee above.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

# Row-norm floor below which a row counts as absent (inactive constraint: all-zero rows).
_TINY = 1e-300
# Correction steps after the Gram-based orthonormalisation: the error after the first pass is at
# most eps / rtol² (1e-4 for rtol = 1e-6, far less unless rows are nearly dependent), after one
# step its square.
_REORTHONORMALISE = 1
# The Cholesky shortcut for a level's own inverse is taken only where σ_min² of Ĵ is certified
# above this fraction of its squared scale (condition below ~1e4): a Gram-based factor is
# accurate there; nearer to rank loss the eigen-decomposition decides.
_FAST_FLOOR = 1e-8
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


def _cholesky_rows(
    G: np.ndarray, rtol: float, atol: float, used: np.ndarray | None = None
) -> np.ndarray:
    """W (K, B, M, M) lower-triangular with W A orthonormal rows (dropped rows zero) for Gram
    matrices G = A Aᵀ (K, B, M, M); only the leading `used[k]` rows of stack k are factored
    (`used` non-decreasing; default all M), the rest of W stays zero.

    Row i is kept when its squared residual after rows < i exceeds rtol² ||a_i||² and atol².
    W's leading c × c block depends on G's leading c × c block only.
    """
    K, B, M, _ = G.shape
    used = np.full(K, M) if used is None else np.asarray(used)
    # Frames last (M, M, K B): every step below is one elementwise pass over all stacks, not
    # one tiny matrix product per stack (numpy's per-matrix overhead dominated at m = 12).
    Gt = np.ascontiguousarray(G.reshape(K * B, M, M).transpose(1, 2, 0))
    Wt = np.zeros((M, M, K * B))
    floor = max(atol * atol, _TINY)
    # A squared residual is only known to about eps x the squared norm: never trust less.
    rel2 = max(rtol * rtol, _GRAM_EPS)
    for i in range(int(used.max(initial=0))):
        s0 = int(np.argmax(used > i)) * B  # stacks k0.. still need row i (a contiguous view)
        gii = Gt[i, i, s0:]
        d2 = gii.copy()
        if i:
            Wi = Wt[:i, :i, s0:]
            c = np.einsum("jlb,lb->jb", Wi, Gt[:i, i, s0:])  # (i, KB): N_j . a_i for j < i
            d2 -= np.einsum("jb,jb->b", c, c)
        keep = (d2 > rel2 * gii) & (gii > floor)
        scale = np.where(keep, 1.0 / np.sqrt(np.where(keep, d2, 1.0)), 0.0)
        if i:
            Wt[i, :i, s0:] = np.einsum("jb,jlb->lb", c, Wi) * -scale
        Wt[i, i, s0:] = scale
    # A strided view, not a copy: the transposing copy cost more than the strided small
    # products that read W afterwards.
    return Wt.transpose(2, 0, 1).reshape(K, B, M, M)


def orthonormal_rows(A: np.ndarray, rtol: float = 1e-6, atol: float = 1e-12) -> np.ndarray:
    """N (B, M, n): orthonormal rows spanning the significant row space of A (B, M, n).

    Rows are taken in order; a row whose residual after the earlier ones is below ``rtol`` × its
    norm (or whose norm is below ``atol``) is dropped (a zero row in N). ``I - Nᵀ N`` is then the
    orthogonal projector onto the (rank-thresholded) null space of A.
    """
    if A.shape[1] == 0:
        return A.copy()
    N = _cholesky_rows((A @ A.swapaxes(1, 2))[None], rtol, atol)[0] @ A
    # The Gram route squares the condition number: restore orthonormality with a step of
    # N <- (I - E/2) N, E = N Nᵀ - I on the kept rows (error E -> O(E²); dropped rows stay 0).
    M = N.shape[1]
    for _ in range(_REORTHONORMALISE):
        E = N @ N.swapaxes(1, 2)
        kept = np.diagonal(E, axis1=1, axis2=2) > 0.5
        E[:, np.arange(M), np.arange(M)] -= kept
        N = N - 0.5 * (E @ N)
    return N


def _damped_inverse_factors(
    S: np.ndarray, scale: np.ndarray, rtol: float, epsilon: float, lam_max: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvectors U (B, m, m) and coefficients (B, m) with Ĵ^{+λ} = Ĵᵀ U diag(coef) Uᵀ, from
    S = Ĵ Ĵᵀ (B, m, m).

    Singular values of Ĵ at or below rtol × scale (B,) (scale: the norm of the unprojected
    rows) or below √_GRAM_EPS × scale count as zero; damping λ² is Maciejewski-Klein's from the
    smallest kept singular value.
    """
    w, U = np.linalg.eigh(S)
    w = np.maximum(w, 0.0)
    sigma = np.sqrt(w)
    # S comes from Gram matrices (a Schur complement): it is known to ~eps x scale² only, so
    # eigenvalues below _GRAM_EPS x scale² are noise whatever rtol asks.
    floor = _GRAM_EPS * np.maximum(scale * scale, w.max(axis=1))
    keep = (sigma > (rtol * scale)[:, None]) & (w > floor[:, None])
    if epsilon > 0.0 and lam_max > 0.0:
        smin = np.where(keep, sigma, np.inf).min(axis=1)
        ratio = np.minimum(smin / epsilon, 1.0)
        lam2 = (lam_max * lam_max) * (1.0 - ratio * ratio)
    else:
        lam2 = np.zeros(w.shape[0])
    coef = np.where(keep, 1.0 / np.where(keep, w + lam2[:, None], 1.0), 0.0)
    return U, coef


def _matvec(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(B, a, b) @ (B, b) -> (B, a)."""
    return (M @ v[:, :, None])[:, :, 0]


def _rmatvec(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(B, a, b)ᵀ @ (B, a) -> (B, b)."""
    return (v[:, None, :] @ M)[:, 0, :]


def _limit_step(u: np.ndarray, max_step: float, scale: np.ndarray | None) -> np.ndarray:
    """u (B, n) scaled down (per frame, direction kept) so no |u_i| / scale_i exceeds max_step."""
    if not np.isfinite(max_step):
        return u
    big = np.abs(u if scale is None else u / scale).max(axis=1, initial=0.0)
    return u * np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]


def _masked_grams(A: np.ndarray, patterns: list[np.ndarray], free: np.ndarray) -> np.ndarray:
    """G (K, B, m, m) with G_k = A diag(patterns[k] & free) Aᵀ for A (B, m, n), `patterns`
    (n,) or (B, n) bool and `free` (B, n) bool.

    When every pattern is a fixed column set (n,), the columns are split into runs of
    consecutive columns contained in the same patterns; each run's Gram is computed once and
    G_k sums the runs of its pattern: one product over the n columns in total instead of one
    per pattern. The runs depend on the patterns only, never on the frames, so each frame's
    result does not depend on the batch it is solved in.
    """
    K, B, m = len(patterns), A.shape[0], A.shape[1]
    if any(np.ndim(p) != 1 for p in patterns):
        M = np.stack([np.broadcast_to(p, free.shape) & free for p in patterns])
        return (A[None] * M[:, :, None, :]) @ A.swapaxes(1, 2)[None]
    # Class of each column: the bit set of the patterns containing it. Runs of consecutive
    # columns in one class are blocks of A: each run's Gram is one product on a plain strided
    # block (no gathered copy of A; recruiting recruits whole joints, so runs are long).
    code = (np.stack(patterns).astype(np.int64) << np.arange(K)[:, None]).sum(axis=0)
    cut = np.flatnonzero(np.diff(code)) + 1
    bounds = [0, *cut.tolist(), code.size] if code.size else []
    runs = [(int(code[a]), a, b) for a, b in pairwise(bounds)]
    runs = [r for r in runs if r[0]]
    if not runs:  # no pattern contains any column
        return np.zeros((K, B, m, m))
    G = np.empty((K, B, m, m))
    Af = A if free.all() else A * free[:, None, :]
    AfT = np.ascontiguousarray(Af.swapaxes(1, 2))
    # Summed per pattern with plain adds, not one (K x runs) @ (runs x B m²) product: that is
    # large enough for OpenBLAS to start its own threads, which then fight the chunk threads.
    # A pattern's first run is copied in, not added to zeros (the same sum, one pass less).
    filled = [False] * K
    for c, a, b in runs:
        g = Af[:, :, a:b] @ AfT[:, a:b, :]
        for k in range(K):
            if c >> k & 1:
                if filled[k]:
                    G[k] += g
                else:
                    G[k] = g
                    filled[k] = True
    for k in range(K):
        if not filled[k]:
            G[k] = 0.0
    return G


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
    patterns = [np.asarray(lv.recruited, dtype=bool) for lv in levels]
    if preserve_error is not None:
        patterns.append(
            np.ones(n, dtype=bool) if preserve_mask is None else np.asarray(preserve_mask, bool)
        )
    masks = [_mask(p, free) for p in patterns]
    # Everything is done on the Gram matrices G_k = A D_k Aᵀ (B, m, m) of the stacked rows A
    # with each level's column mask D_k: one batched product for every level. Level k's
    # projector is I - N_kᵀ N_k with N_k = W_k A_{<k} D_k orthonormal (W_k from the thresholded
    # Cholesky of G_k's leading block, highest rows first); Ĵ_k Ĵ_kᵀ is the Schur complement
    # G_k[R, R] - Cᵀ C with C = W_k G_k[H, R], and the update Ĵ_kᵀ y = D_k A_{≤k}ᵀ c with c in
    # row space: nothing (B, m, n) but the Gram product and a few matrix-vector products.
    A = np.concatenate([lv.J for lv in levels], axis=1) if levels else np.zeros((B, 0, n))
    counts = np.cumsum([0] + [lv.J.shape[1] for lv in levels])  # rows above level k: counts[k]
    m = int(counts[-1])
    D = np.stack(masks).astype(float)  # (K, B, n), K = levels (+ preservation)
    if not m:
        W = G = np.zeros((len(masks), B, 0, 0))
    else:
        G = _masked_grams(A, patterns, free)  # (K, B, m, m): G_k = A D_k Aᵀ
        # Thresholded Cholesky in priority order over the rows of levels <= k (all rows for
        # preservation): the block of the higher rows gives N_k, the level's own block the
        # Cholesky factor of Ĵ_k Ĵ_kᵀ (its Schur complement), used below when well-conditioned.
        used = np.append(counts[1:], m)[: len(masks)]
        W = _cholesky_rows(G, params.rtol, params.atol, used)

    def null_part(k: int, v: np.ndarray) -> np.ndarray:
        """v (B, n) (supported on D_k) minus its part in the row space of A_{<k} D_k.

        Applied twice: one projection through the Gram matrices leaves ~eps x cond² x |v| of
        the row space, and |v| may be far larger than the result (a nearly singular level's
        update is mostly removed here), so a second one (iterative refinement) always follows.
        """
        c = int(counts[k])
        if c == 0:
            return v
        Ah, Wk, Dk = A[:, :c], W[k, :, :c, :c], D[k]
        for _ in range(2):
            z = _matvec(Wk, _matvec(Ah, v))  # N v  (B, c)
            v = v - Dk * _rmatvec(Ah, _rmatvec(Wk, z))  # v - Nᵀ N v
        return v

    for k, lv in enumerate(levels):
        c, c1 = int(counts[k]), int(counts[k + 1])
        r = lv.e - _matvec(lv.J, dtheta)  # compensation: what the steps so far already do
        # y = (Ĵ Ĵᵀ + λ²)^+ r. Where the Cholesky factor of Ĵ Ĵᵀ (W's own block: Ĵ Ĵᵀ =
        # (Wrrᵀ Wrr)^-1) kept every row and certifies σ_min² >= 1 / ||Wrr||_F² above both the
        # damping threshold ε² and the rank threshold, the step is undamped and full-rank:
        # y = Wrrᵀ Wrr r. Elsewhere (near a singularity) the eigen-decomposition decides.
        Wrr = W[k, :, c:c1, c:c1]
        Srr = G[k, :, c:c1, c:c1]
        scale = np.maximum(np.sqrt(np.trace(Srr, axis1=1, axis2=2)), params.atol)
        y = _rmatvec(Wrr, _matvec(Wrr, r))
        lim2 = np.maximum((params.rtol * scale) ** 2, params.damping_epsilon**2)
        lim2 = np.maximum(lim2, _FAST_FLOOR * scale * scale)
        inv_trace = (Wrr * Wrr).sum(axis=(1, 2))
        fast = np.all(np.diagonal(Wrr, axis1=1, axis2=2) > 0, axis=1) & (inv_trace * lim2 < 1)
        slow = np.flatnonzero(~fast)
        if slow.size:
            S = Srr[slow]
            if c:
                C = W[k, slow, :c, :c] @ G[k, slow, :c, c:c1]  # N_k J_kᵀ  (b, c, m_k)
                S = S - C.swapaxes(1, 2) @ C  # Ĵ Ĵᵀ = J D Jᵀ - J D Nᵀ N D Jᵀ
            U, coef = _damped_inverse_factors(
                S, scale[slow], params.rtol, params.damping_epsilon, params.damping_max
            )
            y[slow] = _matvec(U, coef * _rmatvec(U, r[slow]))
        u = null_part(k, D[k] * _rmatvec(lv.J, y))  # Ĵᵀ y = P_k D_k J_kᵀ y
        dtheta = dtheta + _limit_step(u, params.max_step, step_scale)
    if preserve_error is not None:
        k = len(levels)
        d = null_part(k, D[k] * (params.preservation_gain * preserve_error))
        d = _limit_step(d, params.max_preservation_step, step_scale)
        if preservation_size is not None:
            preservation_size[:] = np.abs(d if step_scale is None else d / step_scale).max(
                axis=1, initial=0.0
            )
        dtheta = dtheta + d
    return dtheta
