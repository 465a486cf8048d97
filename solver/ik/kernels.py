"""The compiled per-frame solver: FK, task errors and Jacobians, the strict-priority step, the
joint-limit clamping loop and the iteration, for one frame at a time, and spans of frames solved
by continuation (each frame warm-started from its solved predecessor).

Everything here is small dense algebra (~12 task rows, ~40 unknowns) written as loops over plain
arrays and compiled with Numba (`cache=True`: compiled once per machine, then loaded from the
cache; `nogil=True`: spans run on threads in parallel). The arrays are built once per set by
`solver.ik.problem` (`Problem`); nothing here allocates per frame beyond small scratch arrays.

Conventions (all arrays float64 unless said otherwise):
- values (V,) a frame's solver values: clip channels with rotations in radians, plus a zero pad
  at index V - 1 for missing slots; theta (n,) the unknowns, `dof_col` (n,) their value index.
- FK rows `r` in topological order over the evaluated joints (M of them): `fk_parent` (M,) row
  of the parent or -1, `fk_offset` (M, 3), `fk_rot_col` / `fk_rot_axis` (M, 3) each rotation
  slot's value index (V - 1: none) and axis 0/1/2, `fk_pos_col` (M, 3) the value index that
  replaces each offset component, or -1.
- unknown i is a rotation slot `dof_slot[i]` (0..2) or a root position axis (3 + axis) of row
  `dof_row[i]`; `moves` (M, n) bool: unknown i moves row r.
- tasks k (K): effector row and offset, `rows` (K, 3, 3) of which the first `task_m[k]` count,
  stacked level by level in `row_start` (K,) of the (m_total,) stacked error; `level_start`
  (L + 1,) the stacked row ranges of the levels; `task_level` (K,); `level_recruit` (L, n) bool.
- goal terms t (T) of task k in `term_start[k]:term_start[k+1]`: `term_row` (T,) row of the
  frame carrying the point or -1 for the world; per frame f weight `term_weight[f, t]` and local
  point `term_point[f, t]` (3,); `constrained` (F, K) bool.
The arrays travel in three tuples (`Problem.kernel_args`): `bounds` (lower, upper, limited, vs,
step_scale), each (n,): the unknowns' limits and scales; `plan` (fk_parent, fk_offset,
fk_rot_col, fk_rot_axis, fk_pos_col, free_rot, free_idx, dof_col, dof_row, dof_slot, moves);
`tasks` (task_row, task_offset, rows, task_m, row_start, task_level, level_start,
level_recruit, term_start, term_row, term_weight, term_point, constrained, task_kind, task_scale,
eff_start, eff_row, eff_point, eff_weight, rot_frame, kind_slot, rot_target, aim_d0).
- task kinds (`task_kind` (K,), constraint-set v2): a point (its effector point: row
  `task_row[k]`, `task_offset[k]`), an orientation (of row task_row[k]), an aim (of the axis
  rows[k, 2] fixed in row task_row[k], from its point task_offset[k]; rows[k, :2] two axes
  orthogonal to it) or the centre of mass. Point and centre-of-mass tasks sum weighted
  effector points: entries eff_start[k]:eff_start[k+1] of `eff_row`, `eff_point` (E, 3),
  `eff_weight` (E,). Angle rows are radians times `task_scale[k]` (a length; 1 for points).
  An orientation's target on frame f is rot_target[f, kind_slot[k]] (3, 3) in the frame of
  row rot_frame[k] (-1: the world); an aim's goal points are its terms (weights a_i /
  max(1, Σ a)) and its original direction aim_d0[f, kind_slot[k]] (3,).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Reassociation and contraction (fused multiply-add) let LLVM vectorise the dot products the
# priority step is made of (latency-bound one FMA after the other otherwise): about 20 % of the
# solve. No finite-math flags: inf and NaN keep their meaning. Results stay deterministic on a
# machine (the same compiled code), and may differ in the last bits between CPUs.
_JIT = {"cache": True, "nogil": True, "fastmath": {"reassoc", "contract"}}
# Small helpers called in the inner loops are inlined into their callers (Numba IR inlining):
# a call with array arguments otherwise costs atomic reference-count updates on each array
# (NRT_incref / NRT_decref), which were a quarter of the solve time, and more when two threads
# touch the same arrays.
_INLINE = {**_JIT, "inline": "always"}

# Settings vector indices (see `settings_vector`).
S_MAX_IT, S_POLISH, S_TOL, S_VTOL, S_PTOL, S_CLAMP = 0, 1, 2, 3, 4, 5
S_RTOL, S_ATOL, S_EPS, S_LAM, S_ALPHA, S_MAX_STEP, S_MAX_PSTEP = 6, 7, 8, 9, 10, 11, 12
S_LIMIT_LOOPS, S_PRESERVE, S_SIZE, S_LM = 13, 14, 15, 16
S_HOLD = 17
S_PULL = 18
S_HOLD_BLEND = 19
N_SETTINGS = 20

# Task kinds (`task_kind`): the effector point(s), the effector's orientation, its aim axis,
# the centre of mass (weighted effector points, like a point).
KIND_POINT, KIND_ORIENTATION, KIND_AIM, KIND_COM = 0, 1, 2, 3

# Below this fraction of the scale² a Gram matrix's eigenvalue is rounding (its entries are
# known to ~eps x scale²): the Cholesky fast path is not trusted there.
_GRAM_FLOOR = 1e-8


@njit(**_INLINE)
def _elementary(axis: int, angle: float, E: np.ndarray) -> None:
    """E (3, 3) = rotation by `angle` radians about coordinate axis `axis`."""
    c, s = np.cos(angle), np.sin(angle)
    for a in range(3):
        for b in range(3):
            E[a, b] = 0.0
    i = axis
    j, k = (i + 1) % 3, (i + 2) % 3
    E[i, i] = 1.0
    E[j, j] = c
    E[k, k] = c
    E[j, k] = -s
    E[k, j] = s


@njit(**_INLINE)
def _copy3(A: np.ndarray, out: np.ndarray) -> None:
    """out (3, 3) = A (3, 3), element by element (an array assignment costs reference counts)."""
    for a in range(3):
        for b in range(3):
            out[a, b] = A[a, b]


@njit(**_INLINE)
def _matmul3(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    for a in range(3):
        for b in range(3):
            out[a, b] = A[a, 0] * B[0, b] + A[a, 1] * B[1, b] + A[a, 2] * B[2, b]


@njit(**_INLINE)
def exp_so3(w, out) -> None:
    """out (3, 3) = exp([w]x), the rotation by |w| radians about w (3,) (Rodrigues)."""
    th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    th = np.sqrt(th2)
    if th < 1e-8:  # series to second order: exact in floating point here
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        a, b = np.sin(th) / th, (1.0 - np.cos(th)) / th2
    x, y, z = w[0], w[1], w[2]
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[2, 2] = 1.0 - b * (x * x + y * y)
    out[0, 1] = b * x * y - a * z
    out[1, 0] = b * x * y + a * z
    out[0, 2] = b * x * z + a * y
    out[2, 0] = b * x * z - a * y
    out[1, 2] = b * y * z - a * x
    out[2, 1] = b * y * z + a * x


@njit(**_JIT)
def log_so3(R, out) -> None:
    """out (3,) = the rotation vector w with exp([w]x) = R (3, 3), |w| <= pi."""
    c = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    th = np.arccos(c)
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    if th < 1e-6:
        f = 0.5 + th * th / 12.0
        out[0], out[1], out[2] = f * vx, f * vy, f * vz
    elif th < 3.0:
        f = th / (2.0 * np.sin(th))
        out[0], out[1], out[2] = f * vx, f * vy, f * vz
    else:  # near pi: the axis from the symmetric part (the skew part vanishes)
        k = 0
        if R[1, 1] > R[k, k]:
            k = 1
        if R[2, 2] > R[k, k]:
            k = 2
        ax = np.empty(3)
        for a in range(3):
            ax[a] = 0.5 * (R[a, k] + R[k, a]) if a != k else R[k, k] - c
        ax /= np.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        v = vx * ax[0] + vy * ax[1] + vz * ax[2]
        if v < 0.0:
            ax = -ax
        for a in range(3):
            out[a] = th * ax[a]


@njit(**_JIT)
def channel_rotation(values, rot_col, rot_axis, out) -> None:
    """out (3, 3) the local rotation of one row's rotation channels (rot_col, rot_axis (3,))."""
    E = np.empty((3, 3))
    T = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            out[a, b] = 1.0 if a == b else 0.0
    for sl in range(3):
        _elementary(rot_axis[sl], values[rot_col[sl]], E)
        _matmul3(out, E, T)
        _copy3(T, out)


@njit(**_INLINE)
def _transform_scratch():
    """Scratch of one joint's local transform: E, Q, T (3, 3) (an elementary rotation, the
    rotation so far, a product) and t (3,) (the translation)."""
    return np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3)


@njit(**_JIT)
def forward(values, fk, free_rot, R_free, R, p, R_par, ax_local) -> None:
    """FK of one frame: R (M, 3, 3) world rotations, p (M, 3) world origins, R_par (M, 3, 3) the
    parent's world rotation (identity for a root), ax_local (M, 3, 3) [r, slot] each rotation
    slot's axis in the parent's frame (after the slots before it). Rows with `free_rot` (M,)
    take their local rotation from R_free (M, 3, 3) instead of their channels. `fk` the FK plan
    (fk_parent, fk_offset, fk_rot_col, fk_rot_axis, fk_pos_col)."""
    fk_parent, fk_offset, fk_rot_col, fk_rot_axis, fk_pos_col = fk
    M = fk_parent.shape[0]
    E, Q, T, t = _transform_scratch()
    # Element loops, no row views: a view of an array updates its reference count atomically.
    for r in range(M):
        if free_rot[r]:
            for a in range(3):
                for b in range(3):
                    Q[a, b] = R_free[r, a, b]
        else:
            for a in range(3):
                for b in range(3):
                    Q[a, b] = 1.0 if a == b else 0.0
            for sl in range(3):
                ax = fk_rot_axis[r, sl]
                for a in range(3):
                    ax_local[r, sl, a] = Q[a, ax]  # column `ax` of the slots so far
                _elementary(ax, values[fk_rot_col[r, sl]], E)
                _matmul3(Q, E, T)
                _copy3(T, Q)
        for a in range(3):
            c = fk_pos_col[r, a]
            t[a] = fk_offset[r, a] if c < 0 else values[c]
        par = fk_parent[r]
        if par < 0:
            for a in range(3):
                for b in range(3):
                    R_par[r, a, b] = 1.0 if a == b else 0.0
                    R[r, a, b] = Q[a, b]
                p[r, a] = t[a]
        else:
            for a in range(3):
                for b in range(3):
                    R_par[r, a, b] = R[par, a, b]
            for a in range(3):
                for b in range(3):
                    R[r, a, b] = (
                        R[par, a, 0] * Q[0, b] + R[par, a, 1] * Q[1, b] + R[par, a, 2] * Q[2, b]
                    )
            for a in range(3):
                p[r, a] = (
                    p[par, a] + R[par, a, 0] * t[0] + R[par, a, 1] * t[1] + R[par, a, 2] * t[2]
                )


@njit(**_JIT)
def unknown_axes(dof_row, dof_slot, R, p, R_par, ax_local, axis, pivot) -> None:
    """axis (n, 3) world direction of each unknown, pivot (n, 3) its joint's world origin.
    Slot 0-2: a rotation channel; 3-5: a root position axis; 6-8: component 0-2 of a free
    joint's rotation increment (about the joint's own axes)."""
    for i in range(dof_row.shape[0]):
        r, s = dof_row[i], dof_slot[i]
        for a in range(3):
            if s >= 6:
                axis[i, a] = R[r, a, s - 6]
            elif s < 3:
                axis[i, a] = (
                    R_par[r, a, 0] * ax_local[r, s, 0]
                    + R_par[r, a, 1] * ax_local[r, s, 1]
                    + R_par[r, a, 2] * ax_local[r, s, 2]
                )
            else:
                axis[i, a] = R_par[r, a, s - 3]
            pivot[i, a] = p[r, a]


@njit(**_INLINE)
def _point(R, p, r, lx, ly, lz, out) -> None:
    """out (3,) = the world position of the point (lx, ly, lz) fixed in row r."""
    for a in range(3):
        out[a] = p[r, a] + R[r, a, 0] * lx + R[r, a, 1] * ly + R[r, a, 2] * lz


@njit(**_INLINE)
def _add_point_jacobian(moves, dof_slot, axis, pivot, r, x, w, J3) -> None:
    """J3 (3, n) += w * d x / d theta for the world point x (3,) fixed in row r."""
    for i in range(dof_slot.shape[0]):
        if not moves[r, i]:
            continue
        if dof_slot[i] < 3 or dof_slot[i] >= 6:  # a rotation
            dx, dy, dz = x[0] - pivot[i, 0], x[1] - pivot[i, 1], x[2] - pivot[i, 2]
            J3[0, i] += w * (axis[i, 1] * dz - axis[i, 2] * dy)
            J3[1, i] += w * (axis[i, 2] * dx - axis[i, 0] * dz)
            J3[2, i] += w * (axis[i, 0] * dy - axis[i, 1] * dx)
        else:
            for a in range(3):
                J3[a, i] += w * axis[i, a]


@njit(**_INLINE)
def _cross(u, v, out) -> None:
    """out (3,) = u × v."""
    out[0] = u[1] * v[2] - u[2] * v[1]
    out[1] = u[2] * v[0] - u[0] * v[2]
    out[2] = u[0] * v[1] - u[1] * v[0]


@njit(**_JIT)
def left_jacobian_inverse(phi, out) -> None:
    """out (3, 3) = J_l(φ)⁻¹ of SO(3), φ (3,) a rotation vector: the rate of φ is J_l(φ)⁻¹ ω
    for the spatial angular velocity ω of exp([φ]x)."""
    th2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    th = np.sqrt(th2)
    if th < 1e-4:  # series: 1/12 + θ²/720, exact in floating point here
        c = 1.0 / 12.0 + th2 / 720.0
    else:
        c = 1.0 / th2 - (1.0 + np.cos(th)) / (2.0 * th * np.sin(th))
    for a in range(3):  # I + c [φ]x² with [φ]x² = φφᵀ - θ² I
        for b in range(3):
            out[a, b] = c * phi[a] * phi[b]
        out[a, a] += 1.0 - c * th2
    # - [φ]x / 2
    out[0, 1] += 0.5 * phi[2]
    out[0, 2] -= 0.5 * phi[1]
    out[1, 0] -= 0.5 * phi[2]
    out[1, 2] += 0.5 * phi[0]
    out[2, 0] += 0.5 * phi[1]
    out[2, 1] -= 0.5 * phi[0]


@njit(**_JIT)
def _orientation_rows(re, rf, Q, R, axis, moves, dof_slot, scale, r0, e, J) -> None:
    """Rows r0..r0+2 of an orientation task: e = scale · log(R* R_eᵀ) with R* = R_F Q (Q (3, 3)
    the frame's target in frame row rf's coordinates, rf = -1: the world) and R_e = R[re], and
    J the Jacobian of -e: scale · J_l(φ)⁻¹ (R_err ω_e - ω_F) per unknown (ω the spatial
    angular velocity each rotation unknown gives the effector and the frame)."""
    X = np.empty((3, 3))
    Y = np.empty((3, 3))
    phi = np.empty(3)
    Jl = np.empty((3, 3))
    w = np.empty(3)
    if rf >= 0:
        _matmul3(R[rf], Q, X)
    else:
        _copy3(Q, X)
    for a in range(3):  # R_err = R* R_eᵀ
        for b in range(3):
            Y[a, b] = X[a, 0] * R[re, b, 0] + X[a, 1] * R[re, b, 1] + X[a, 2] * R[re, b, 2]
    log_so3(Y, phi)
    left_jacobian_inverse(phi, Jl)
    for q in range(3):
        e[r0 + q] = scale * phi[q]
    for i in range(dof_slot.shape[0]):
        w[0], w[1], w[2] = 0.0, 0.0, 0.0
        if dof_slot[i] < 3 or dof_slot[i] >= 6:  # a rotation; translations turn nothing
            if moves[re, i]:
                for a in range(3):
                    w[a] += Y[a, 0] * axis[i, 0] + Y[a, 1] * axis[i, 1] + Y[a, 2] * axis[i, 2]
            if rf >= 0 and moves[rf, i]:
                for a in range(3):
                    w[a] -= axis[i, a]
        for q in range(3):
            J[r0 + q, i] = scale * (Jl[q, 0] * w[0] + Jl[q, 1] * w[1] + Jl[q, 2] * w[2])


@njit(**_JIT)
def aim_blend(d0, D, w, out) -> None:
    """out (3,) = exp(Σ_t w_t u_t) d0: the blended aim direction (constraint-set-v2.md), d0 (3,)
    the original direction (unit), D (T, 3) the goals' directions (any length), w (T,) their
    weights a_t / max(1, Σ a), u_t the rotation vector taking d0 onto D_t on the shortest arc."""
    W = np.zeros(3)
    cr = np.empty(3)
    for t in range(D.shape[0]):
        _cross(d0, D[t], cr)
        sc = np.sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2])
        dt = d0[0] * D[t, 0] + d0[1] * D[t, 1] + d0[2] * D[t, 2]
        ang = np.arctan2(sc, dt)
        if sc > 1e-300:
            for a in range(3):
                W[a] += w[t] * ang * cr[a] / sc
        elif dt < 0.0:  # opposite: any axis perpendicular to d0 is a shortest arc
            k = 0
            if abs(d0[1]) < abs(d0[k]):
                k = 1
            if abs(d0[2]) < abs(d0[k]):
                k = 2
            ek = np.zeros(3)
            ek[k] = 1.0
            _cross(d0, ek, cr)
            sc = np.sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2])
            for a in range(3):
                W[a] += w[t] * np.pi * cr[a] / sc
    th = np.sqrt(W[0] * W[0] + W[1] * W[1] + W[2] * W[2])
    if th == 0.0:
        for a in range(3):
            out[a] = d0[a]
        return
    kx = np.empty(3)
    for a in range(3):
        kx[a] = W[a] / th
    _cross(kx, d0, cr)
    kd = kx[0] * d0[0] + kx[1] * d0[1] + kx[2] * d0[2]
    c, s = np.cos(th), np.sin(th)
    for a in range(3):
        out[a] = d0[a] * c + cr[a] * s + kx[a] * kd * (1.0 - c)


# An aim goal closer to the effector point than this times the task's scale has no direction:
# 1e-6 of the figure's size with the default angle length of 0.1 size (constraint-set-v2.md).
AIM_MIN_DISTANCE = 1e-5

# Central-difference step of the blended aim direction's derivative in the goal directions:
# a closed-form map of a few 3-vectors (aim_blend), differentiated to ~1e-10.
_AIM_FD_STEP = 1e-6


@njit(**_JIT)
def _aim_rows(f, k, R, p, axis, pivot, moves, dof_slot, tasks, r0, e, J) -> bool:
    """Rows r0, r0+1 of an aim task: the effector's axis a = R_e a_local should point along the
    blended direction d towards the goal points (aim_blend). With b1, b2 the effector's local
    axes orthogonal to a (rows[k]: b1, b2, a_local) turned to the world, v = (b1·d, b2·d),
    c = a·d and φ = atan2(|v|, c) the angle between a and d, e = scale · φ v / |v| (the
    rotation that turns a onto d, in b1, b2 coordinates; |e| = scale · φ) and J the Jacobian of
    -e (every dependence on the unknowns: the axes turning with the effector, and d through
    the effector point and the goal points). Returns False (zero rows) where a goal with weight
    is closer to the effector point than AIM_MIN_DISTANCE x scale: no direction there."""
    task_row, task_offset, rows, scale_k = tasks[0], tasks[1], tasks[2], tasks[14]
    term_start, term_row, term_weight, term_point = tasks[8], tasks[9], tasks[10], tasks[11]
    kind_slot, aim_d0 = tasks[20], tasks[22]
    n = dof_slot.shape[0]
    re = task_row[k]
    scale = scale_k[k]
    x = np.empty(3)
    _point(R, p, re, task_offset[k, 0], task_offset[k, 1], task_offset[k, 2], x)
    Jx = np.zeros((3, n))
    _add_point_jacobian(moves, dof_slot, axis, pivot, re, x, 1.0, Jx)
    B = np.empty((3, 3))  # world b1, b2, a
    for q in range(3):
        for a in range(3):
            B[q, a] = (
                R[re, a, 0] * rows[k, q, 0]
                + R[re, a, 1] * rows[k, q, 1]
                + R[re, a, 2] * rows[k, q, 2]
            )
    t0, t1 = term_start[k], term_start[k + 1]
    nt = t1 - t0
    D = np.empty((nt, 3))
    wt = np.empty(nt)
    dD = np.zeros((nt, 3, n))
    y = np.empty(3)
    Jy = np.empty((3, n))
    total = 0.0
    for t in range(nt):
        wt[t] = term_weight[f, t0 + t]
        total += wt[t]
        tr = term_row[t0 + t]
        tp = term_point
        for a in range(3):
            for i in range(n):
                Jy[a, i] = 0.0
        if tr < 0:
            for a in range(3):
                y[a] = tp[f, t0 + t, a]
        else:
            _point(R, p, tr, tp[f, t0 + t, 0], tp[f, t0 + t, 1], tp[f, t0 + t, 2], y)
            _add_point_jacobian(moves, dof_slot, axis, pivot, tr, y, 1.0, Jy)
        dist2 = 0.0
        for a in range(3):
            D[t, a] = y[a] - x[a]
            dist2 += D[t, a] * D[t, a]
        dist = np.sqrt(dist2)
        if dist < AIM_MIN_DISTANCE * scale:
            if wt[t] > 0.0:
                for q in range(2):
                    e[r0 + q] = 0.0
                    for i in range(n):
                        J[r0 + q, i] = 0.0
                return False
            D[t, 0], D[t, 1], D[t, 2] = 1.0, 0.0, 0.0  # no weight: any direction
            continue
        for a in range(3):
            D[t, a] /= dist
        for i in range(n):  # dD = (I - D Dᵀ) (dy - dx) / |y - x|
            g0, g1, g2 = Jy[0, i] - Jx[0, i], Jy[1, i] - Jx[1, i], Jy[2, i] - Jx[2, i]
            dg = D[t, 0] * g0 + D[t, 1] * g1 + D[t, 2] * g2
            dD[t, 0, i] = (g0 - D[t, 0] * dg) / dist
            dD[t, 1, i] = (g1 - D[t, 1] * dg) / dist
            dD[t, 2, i] = (g2 - D[t, 2] * dg) / dist
    d0 = aim_d0[f, kind_slot[k]]
    d = np.empty(3)
    dd = np.zeros((3, n))
    if total == 0.0:  # held: the original direction
        for a in range(3):
            d[a] = d0[a]
    elif nt == 1 and wt[0] == 1.0:  # fully active single goal: d is its direction
        for a in range(3):
            d[a] = D[0, a]
            for i in range(n):
                dd[a, i] = dD[0, a, i]
    else:
        aim_blend(d0, D, wt, d)
        hi, lo = np.empty(3), np.empty(3)
        h = _AIM_FD_STEP
        for t in range(nt):
            for c in range(3):
                keep = D[t, c]
                D[t, c] = keep + h
                aim_blend(d0, D, wt, hi)
                D[t, c] = keep - h
                aim_blend(d0, D, wt, lo)
                D[t, c] = keep
                for a in range(3):
                    g = (hi[a] - lo[a]) / (2.0 * h)
                    for i in range(n):
                        dd[a, i] += g * dD[t, c, i]
    v1 = B[0, 0] * d[0] + B[0, 1] * d[1] + B[0, 2] * d[2]
    v2 = B[1, 0] * d[0] + B[1, 1] * d[1] + B[1, 2] * d[2]
    c = B[2, 0] * d[0] + B[2, 1] * d[1] + B[2, 2] * d[2]
    sn = np.sqrt(v1 * v1 + v2 * v2)
    phi = np.arctan2(sn, c)
    if sn < 1e-4 and c > 0.0:  # series of φ / sin φ and (sin φ - φ cos φ) / sin³ φ
        s = 1.0 + phi * phi / 6.0
        gf = 1.0 / 3.0 + 2.0 * phi * phi / 15.0
    elif sn > 0.0:
        s = phi / sn
        gf = (sn - phi * c) / (sn * sn * sn)
    else:  # exactly opposite: turn about b2
        e[r0] = scale * np.pi
        e[r0 + 1] = 0.0
        s, gf, v1, v2 = 0.0, 0.0, 0.0, 0.0
    if sn > 0.0 or c > 0.0:
        e[r0] = scale * s * v1
        e[r0 + 1] = scale * s * v2
    w3 = np.empty(3)
    db = np.empty(3)
    ax = np.empty(3)
    for i in range(n):
        rot = (dof_slot[i] < 3 or dof_slot[i] >= 6) and moves[re, i]
        for a in range(3):
            ax[a] = axis[i, a] if rot else 0.0
        dv = np.zeros(2)
        for q in range(2):
            _cross(ax, B[q], db)
            dv[q] = (db[0] * d[0] + db[1] * d[1] + db[2] * d[2]) + (
                B[q, 0] * dd[0, i] + B[q, 1] * dd[1, i] + B[q, 2] * dd[2, i]
            )
        _cross(ax, B[2], w3)
        dc = (w3[0] * d[0] + w3[1] * d[1] + w3[2] * d[2]) + (
            B[2, 0] * dd[0, i] + B[2, 1] * dd[1, i] + B[2, 2] * dd[2, i]
        )
        vdv = v1 * dv[0] + v2 * dv[1]
        common = gf * (c * vdv - sn * sn * dc)
        J[r0, i] = -scale * (s * dv[0] + v1 * common)
        J[r0 + 1, i] = -scale * (s * dv[1] + v2 * common)
    return True


@njit(**_JIT)
def task_rows(f, R, p, axis, pivot, moves, dof_slot, tasks, e, J) -> None:
    """Every task's error e (m_total,) and Jacobian J (m_total, n) of that error's negative
    (the solver steps along +J^+ e); zero rows where a task is not constrained on frame f.

    Point and centre-of-mass tasks: e = rows @ (g - x), x the weighted sum of the task's
    effector points (one point for a point task; each segment's centre with its mass share for
    the centre of mass); g is re-evaluated in the current pose: a goal fixed in a moving frame
    follows it, and its Jacobian is subtracted (the relative Jacobian). Orientation and aim
    tasks: `_orientation_rows`, `_aim_rows`, angles times the task's scale (a length)."""
    task_row, rows, task_m, row_start = tasks[0], tasks[2], tasks[3], tasks[4]
    term_start, term_row, term_weight, term_point = tasks[8], tasks[9], tasks[10], tasks[11]
    constrained = tasks[12]
    task_kind, task_scale = tasks[13], tasks[14]
    eff_start, eff_row, eff_point, eff_weight = tasks[15], tasks[16], tasks[17], tasks[18]
    rot_frame, kind_slot, rot_target = tasks[19], tasks[20], tasks[21]
    n = dof_slot.shape[0]
    K = task_row.shape[0]
    x = np.empty(3)
    y = np.empty(3)
    g = np.empty(3)
    J3 = np.empty((3, n))
    for k in range(K):
        r0, m = row_start[k], task_m[k]
        kind = task_kind[k]
        live = constrained[f, k]
        if live and kind == KIND_ORIENTATION:
            Q = rot_target[f, kind_slot[k]]
            _orientation_rows(
                task_row[k], rot_frame[k], Q, R, axis, moves, dof_slot, task_scale[k], r0, e, J
            )
            continue
        if live and kind == KIND_AIM:
            _aim_rows(f, k, R, p, axis, pivot, moves, dof_slot, tasks, r0, e, J)
            continue
        if not live:
            for q in range(m):
                e[r0 + q] = 0.0
                for i in range(n):
                    J[r0 + q, i] = 0.0
            continue
        for a in range(3):
            x[a] = 0.0
            g[a] = 0.0
            for i in range(n):
                J3[a, i] = 0.0
        for s in range(eff_start[k], eff_start[k + 1]):
            ws = eff_weight[s]
            _point(R, p, eff_row[s], eff_point[s, 0], eff_point[s, 1], eff_point[s, 2], y)
            for a in range(3):
                x[a] += ws * y[a]
            _add_point_jacobian(moves, dof_slot, axis, pivot, eff_row[s], y, ws, J3)
        for t in range(term_start[k], term_start[k + 1]):
            w = term_weight[f, t]
            if term_row[t] < 0:
                for a in range(3):
                    g[a] += w * term_point[f, t, a]
            else:
                tp = term_point
                _point(R, p, term_row[t], tp[f, t, 0], tp[f, t, 1], tp[f, t, 2], y)
                for a in range(3):
                    g[a] += w * y[a]
                if w != 0.0:
                    _add_point_jacobian(moves, dof_slot, axis, pivot, term_row[t], y, -w, J3)
        for a in range(3):
            y[a] = g[a] - x[a]  # the error in the world
        fr = _goal_frame(f, k, term_start, term_row, term_weight) if m == 3 else -1
        if fr >= 0:
            _to_goal_frame(fr, R, axis, moves, dof_slot, y, J3)
        for q in range(m):
            acc = 0.0
            for a in range(3):
                acc += rows[k, q, a] * y[a]
            e[r0 + q] = acc
            for i in range(n):
                J[r0 + q, i] = (
                    rows[k, q, 0] * J3[0, i] + rows[k, q, 1] * J3[1, i] + rows[k, q, 2] * J3[2, i]
                )


@njit(**_INLINE)
def _goal_frame(f, k, term_start, term_row, term_weight) -> int:
    """The row of the one moving frame that holds all of task k's goal weight on frame f, or
    -1 (some weight in the world, or in two frames)."""
    fr = -1
    for t in range(term_start[k], term_start[k + 1]):
        if term_weight[f, t] != 0.0:
            if term_row[t] < 0 or (fr >= 0 and term_row[t] != fr):
                return -1
            fr = term_row[t]
    return fr


@njit(**_INLINE)
def _to_goal_frame(fr, R, axis, moves, dof_slot, d, J3) -> None:
    """A point task's world error d (3,) and Jacobian J3 (3, n) (of the error's negative) in
    the axes of the goal's frame, row fr: d <- R_frᵀ d, J3 <- R_frᵀ (J3 + a_i × d) for each
    rotation unknown i (world axis a_i) that turns the frame.

    A goal in a moving frame (the root's, say) and its effector turn together with that frame,
    so turning it changes what the task achieves in no way; in world axes it would still turn
    the error vector, which for an unmet goal (a conflicting level) makes that turn a task
    direction, not a null-space one: preservation could then not bring the frame back to the
    original (jump's hips stalled and caught up in steps). Rotation keeps every norm, so the
    task's error and its least-squares steps are what they were."""
    for i in range(dof_slot.shape[0]):
        if moves[fr, i] and (dof_slot[i] < 3 or dof_slot[i] >= 6):
            J3[0, i] += axis[i, 1] * d[2] - axis[i, 2] * d[1]
            J3[1, i] += axis[i, 2] * d[0] - axis[i, 0] * d[2]
            J3[2, i] += axis[i, 0] * d[1] - axis[i, 1] * d[0]
    d0, d1, d2 = d[0], d[1], d[2]
    for a in range(3):
        d[a] = R[fr, 0, a] * d0 + R[fr, 1, a] * d1 + R[fr, 2, a] * d2
    for i in range(dof_slot.shape[0]):
        c0, c1, c2 = J3[0, i], J3[1, i], J3[2, i]
        for a in range(3):
            J3[a, i] = R[fr, 0, a] * c0 + R[fr, 1, a] * c1 + R[fr, 2, a] * c2


@njit(**_JIT)
def _basis(A, r0, c, N, rtol, atol, count) -> int:
    """Extend the orthonormal rows N[:count] (spanning A[:r0]) with rows r0..c-1 of A (·, n);
    returns the new count. A row whose residual after the rows before it is at most rtol x
    its norm (or atol) is dropped: dependent rows go in priority order. Gram-Schmidt with a
    second orthogonalisation pass (twice is enough)."""
    n = A.shape[1]
    v = np.empty(n)
    for q in range(r0, c):
        norm2 = 0.0
        for i in range(n):
            v[i] = A[q, i]
            norm2 += v[i] * v[i]
        if norm2 <= atol * atol:
            continue
        _project_out(N, count, v)
        res2 = 0.0
        for i in range(n):
            res2 += v[i] * v[i]
        if res2 <= rtol * rtol * norm2 or res2 <= atol * atol:
            continue
        s = 1.0 / np.sqrt(res2)
        for i in range(n):
            N[count, i] = v[i] * s
        count += 1
    return count


@njit(**_JIT)
def _cholesky_factor(S) -> float:
    """Cholesky factor L of a small symmetric S (m, m), in place (lower triangle). Returns a
    lower bound on S's smallest eigenvalue, 1 / ||L⁻¹||_F² (0 if S is not positive
    definite)."""
    m = S.shape[0]
    for j in range(m):
        d = S[j, j]
        for k in range(j):
            d -= S[j, k] * S[j, k]
        if not d > 0.0:
            return 0.0
        S[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            x = S[i, j]
            for k in range(j):
                x -= S[i, k] * S[j, k]
            S[i, j] = x / S[j, j]
    inv2 = 0.0  # ||L⁻¹||_F², column by column of L⁻¹ (forward substitution on unit vectors)
    col = np.empty(m)
    for j in range(m):
        for i in range(m):
            x = 1.0 if i == j else 0.0
            for k in range(i):
                x -= S[i, k] * col[k]
            col[i] = x / S[i, i]
            inv2 += col[i] * col[i]
    return 1.0 / inv2


@njit(**_INLINE)
def _cholesky_apply(L, r, y) -> None:
    """y = (L Lᵀ)⁻¹ r for the factor L of `_cholesky_factor`."""
    m = L.shape[0]
    for i in range(m):  # forward: L z = r
        x = r[i]
        for k in range(i):
            x -= L[i, k] * y[k]
        y[i] = x / L[i, i]
    for i in range(m - 1, -1, -1):  # back: Lᵀ y = z
        x = y[i]
        for k in range(i + 1, m):
            x -= L[k, i] * y[k]
        y[i] = x / L[i, i]


@njit(**_JIT)
def _cholesky_solve(S, r, y) -> float:
    """y = S⁻¹ r for a small symmetric S (m, m) by Cholesky, in place of S; returns the bound
    of `_cholesky_factor` (y is undefined where it is 0)."""
    bound = _cholesky_factor(S)
    if bound > 0.0:
        _cholesky_apply(S, r, y)
    return bound


@njit(**_JIT)
def _null_part_gram(Af, v, floor_rel, atol) -> bool:
    """v (n,) minus its part in the row space of Af (m, n), through the Gram matrix Af Afᵀ
    (rows of norm at most atol skipped, as Gram-Schmidt drops them), applied twice (one step
    of iterative refinement). Returns False, leaving v unchanged, where the Gram matrix is not
    certified well conditioned (smallest eigenvalue bound below `floor_rel` x its largest
    diagonal): the caller then uses Gram-Schmidt, which decides the rank row by row."""
    m, n = Af.shape
    keep = np.empty(m, dtype=np.int64)
    mk = 0
    big = 0.0
    for q in range(m):
        acc = 0.0
        for i in range(n):
            acc += Af[q, i] * Af[q, i]
        if acc > atol * atol:
            keep[mk] = q
            mk += 1
            big = max(big, acc)
    if mk == 0:
        return True
    G = np.empty((mk, mk))
    for a in range(mk):
        for b in range(a + 1):
            acc = 0.0
            for i in range(n):
                acc += Af[keep[a], i] * Af[keep[b], i]
            G[a, b] = acc
            G[b, a] = acc
    if not _cholesky_factor(G) > floor_rel * big:
        return False
    z = np.empty(mk)
    y = np.empty(mk)
    for _ in range(2):
        for a in range(mk):
            acc = 0.0
            for i in range(n):
                acc += Af[keep[a], i] * v[i]
            z[a] = acc
        _cholesky_apply(G, z, y)
        for i in range(n):
            acc = 0.0
            for a in range(mk):
                acc += Af[keep[a], i] * y[a]
            v[i] -= acc
    return True


@njit(**_INLINE)
def _project_out(N, count, v) -> None:
    """v (n,) minus its part in the span of N[:count] (orthonormal). Classical Gram-Schmidt,
    repeated once where the first pass cancelled most of v (|v| fell below 1/√2 of what it
    was: Daniel-Gragg-Kaufman-Stewart), the case where rounding leaves a part in the span;
    twice is enough."""
    if count == 0:
        return
    n = v.shape[0]
    before = 0.0
    for i in range(n):
        before += v[i] * v[i]
    for _ in range(2):
        for b in range(count):
            d = 0.0
            for i in range(n):
                d += N[b, i] * v[i]
            for i in range(n):
                v[i] -= d * N[b, i]
        after = 0.0
        for i in range(n):
            after += v[i] * v[i]
        if after >= 0.5 * before:
            return
        before = after


@njit(**_INLINE)
def _project_out_row(N, count, V, q) -> None:
    """`_project_out` on row q of V (·, n), without a row view."""
    if count == 0:
        return
    n = V.shape[1]
    before = 0.0
    for i in range(n):
        before += V[q, i] * V[q, i]
    for _ in range(2):
        for b in range(count):
            d = 0.0
            for i in range(n):
                d += N[b, i] * V[q, i]
            for i in range(n):
                V[q, i] -= d * N[b, i]
        after = 0.0
        for i in range(n):
            after += V[q, i] * V[q, i]
        if after >= 0.5 * before:
            return
        before = after


@njit(**_INLINE)
def _limit_step(u, max_step, step_scale) -> None:
    """Scale u (n,) down (direction kept) so that no |u_i| / step_scale_i exceeds max_step."""
    big = 0.0
    for i in range(u.shape[0]):
        big = max(big, abs(u[i]) / step_scale[i])
    if big > max_step:
        f = max_step / big
        for i in range(u.shape[0]):
            u[i] *= f


@njit(**_INLINE)
def _gather_columns(A, mask, cols) -> np.ndarray:
    """The columns of A (m, n) where `mask` (n,), as a new contiguous array (m, k), their
    indices in cols[:k]."""
    k = 0
    for i in range(mask.shape[0]):
        if mask[i]:
            cols[k] = i
            k += 1
    Ac = np.empty((A.shape[0], k))
    for q in range(A.shape[0]):
        for j in range(k):
            Ac[q, j] = A[q, cols[j]]
    return Ac


@njit(**_INLINE)
def _add_scattered(u, cols, out) -> None:
    """out[cols[j]] += u[j] for the k = u.shape[0] entries of u."""
    for j in range(u.shape[0]):
        out[cols[j]] += u[j]


@njit(**_JIT)
def priority_step(
    A, e, level_start, level_recruit, lm, free, start, pe, preserve, step_scale, st, N, out, pull
) -> float:
    """One strict-priority update: out (n,) = Δθ for the stacked task rows A (m_total, n), their
    errors e (m_total,), the levels `level_start` (L + 1,) highest first, each with its column
    mask `level_recruit[k] & free`. `start` (n,) is a fixed part of Δθ (columns clamped at a
    limit, not free); `pe` (n,) the preservation error θ_orig - θ, used when `preserve`;
    `lm` (L,) each level's Levenberg-Marquardt factor: λ² >= lm |e_k|². N (m_total, n) is
    scratch. Returns the preservation step's size (max |Δ_i| / step_scale_i).

    Level k's update lies in its columns and in the null space of every higher row (the higher
    levels' FULL rows: their effectors must not move even through columns they do not recruit):
        u_k = Ĵ_k^{+λ} (e_k - J_k Δθ),   Ĵ_k = J_k D_k P_k,   P_k = I - N_kᵀ N_k on D_k
    with N_k an orthonormal basis of the higher rows restricted to D_k, and Maciejewski-Klein
    damping of Ĵ_k. Preservation is the lowest level: Δθ += P_all α pe.

    `pull` = (pull_to, gain, pull_w). With gain > 0 (the final pass near the first pass's
    pops: solver.ik.edit), each level's step is also pulled towards `pull_to` (n,) (the
    low-passed first-pass edit's pose - θ, in scaled unknowns) along the level's kept singular
    directions v_q:
        u_k minimises |Ĵ_k u - r_k|² + λ² |u|² + Σ_q μ_q (v_q · (u - pull_to))²,
        μ_q = gain w_k · w_k / (w_k + σ_q²),   w_k = pull_w[k],
    pull_w[k] being the level's squared error in the first pass times the pop gate (0 where the
    first pass met it or did not pop). The pull fades where a direction can fix the error
    (σ_q² >> w_k) and holds where it cannot: where an unmet level's optimum jumps between
    branches, the level follows the smoothed edit instead (docs/solver.md).
    """
    m_total, n = A.shape
    L = level_start.shape[0] - 1
    pull_to, gain, pull_w = pull
    rtol, atol = st[S_RTOL], st[S_ATOL]
    eps, lam_max = st[S_EPS], st[S_LAM]
    for i in range(n):
        out[i] = start[i]
    # Each level works on its own columns only (a limb's rows are zero elsewhere): A's
    # columns `cols[:nk]` copied to Acn, the basis N[:count] in those coordinates. Element
    # loops throughout, no array expressions or row views (each costs atomic reference counts).
    cols = np.empty(n, dtype=np.int64)
    basis_mask = np.zeros(n, dtype=np.bool_)
    Acn = np.empty((m_total, 0))
    count = 0
    nk = 0
    basis_rows = -1  # rows of A the basis N[:count] spans (with basis_mask); -1: none yet
    for k in range(L):
        c, c1 = level_start[k], level_start[k + 1]
        mk = c1 - c
        if mk == 0:
            continue
        same = basis_rows >= 0
        for i in range(n):
            same = same and (level_recruit[k, i] and free[i]) == basis_mask[i]
        # Levels recruiting the same columns share one basis, extended level by level.
        if not same:
            for i in range(n):
                basis_mask[i] = level_recruit[k, i] and free[i]
            Acn = _gather_columns(A, basis_mask, cols)
            nk = Acn.shape[1]
            count, basis_rows = 0, 0
        count = _basis(Acn, basis_rows, c, N, rtol, atol, count)
        basis_rows = c
        if nk == 0:  # every column of the level is clamped or not recruited
            continue
        # Ĵ: the level's rows with the higher rows' span removed; r the compensated error.
        Jh = np.empty((mk, nk))
        r = np.empty(mk)
        scale2 = 0.0
        e2 = 0.0
        for q in range(mk):
            acc = 0.0
            for i in range(n):
                acc += A[c + q, i] * out[i]
            for j in range(nk):
                Jh[q, j] = Acn[c + q, j]
                scale2 += Jh[q, j] * Jh[q, j]
            r[q] = e[c + q] - acc
            e2 += e[c + q] * e[c + q]
            _project_out_row(N, count, Jh, q)
        scale = max(np.sqrt(scale2), atol)
        lam2_lm = lm[k] * e2
        # Fast path: y = (Ĵ Ĵᵀ + λ²)⁻¹ r by Cholesky where its factor certifies σ_min² above
        # the damping threshold ε², the rank threshold and the floor below which Ĵ Ĵᵀ (a Gram
        # matrix: it squares the condition number) cannot be trusted; elsewhere the SVD of Ĵ.
        S = np.empty((mk, mk))
        for a in range(mk):
            for b in range(a + 1):
                acc = 0.0
                for j in range(nk):
                    acc += Jh[a, j] * Jh[b, j]
                S[a, b] = acc
                S[b, a] = acc
            S[a, a] += lam2_lm
        y = np.empty(mk)
        uc = np.zeros(nk)
        floor = max(max(eps * eps, (rtol * scale) ** 2), _GRAM_FLOOR * scale * scale)
        mu = gain * pull_w[k]
        if mu > 0.0:  # the pull on the level's columns, in the higher rows' null space
            ac = np.empty(nk)
            for j in range(nk):
                ac[j] = pull_to[cols[j]]
            _project_out(N, count, ac)
            _damped_svd_step(
                Jh, r, rtol * scale, atol, eps, lam_max, lam2_lm, uc, ac, mu, pull_w[k]
            )
        elif _cholesky_solve(S, r, y) - lam2_lm > floor:
            for j in range(nk):
                acc = 0.0
                for q in range(mk):
                    acc += Jh[q, j] * y[q]
                uc[j] = acc
        else:  # no pull: `uc` stands in for its (unread) offset
            _damped_svd_step(Jh, r, rtol * scale, atol, eps, lam_max, lam2_lm, uc, uc, 0.0, 0.0)
        _project_out(N, count, uc)
        u = np.zeros(n)
        _add_scattered(uc, cols, u)
        _limit_step(u, st[S_MAX_STEP], step_scale)
        for i in range(n):
            out[i] += u[i]
    if not preserve:
        return 0.0
    # Preservation in the null space of every row, on the free columns.
    Af = _gather_columns(A, free, cols)
    nf = Af.shape[1]
    uc = np.empty(nf)
    for j in range(nf):
        uc[j] = st[S_ALPHA] * pe[cols[j]]
    if not _null_part_gram(Af, uc, _GRAM_FLOOR, atol):
        count = _basis(Af, 0, m_total, N, rtol, atol, 0)
        _project_out(N, count, uc)
    u = np.zeros(n)
    _add_scattered(uc, cols, u)
    _limit_step(u, st[S_MAX_PSTEP], step_scale)
    size = 0.0
    for i in range(n):
        size = max(size, abs(u[i]) / step_scale[i])
        out[i] += u[i]
    return size


@njit(**_JIT)
def _householder_lq(A, Hv, beta) -> None:
    """A (m, n), m <= n, reduced in place to [L 0] = A H_0 ... H_{m-1} with L (m, m) lower
    triangular in A[:, :m]; reflector j is I - beta[j] v vᵀ on coordinates j.., v =
    Hv[j, j:] (Hv (m, n) scratch). Backward stable: L's singular values are A's."""
    m, n = A.shape
    for j in range(m):
        norm2 = 0.0
        for i in range(j, n):
            norm2 += A[j, i] * A[j, i]
        if norm2 == 0.0:
            beta[j] = 0.0
            continue
        alpha = -np.sqrt(norm2) if A[j, j] >= 0.0 else np.sqrt(norm2)
        vv = 0.0
        for i in range(j, n):
            Hv[j, i] = A[j, i]
        Hv[j, j] -= alpha
        for i in range(j, n):
            vv += Hv[j, i] * Hv[j, i]
        beta[j] = 2.0 / vv
        for q in range(j, m):  # rows j.. of A times the reflector
            d = 0.0
            for i in range(j, n):
                d += A[q, i] * Hv[j, i]
            d *= beta[j]
            for i in range(j, n):
                A[q, i] -= d * Hv[j, i]


@njit(**_JIT)
def _jacobi_svd(B, W, sig) -> None:
    """One-sided (Hestenes) Jacobi SVD of a small square B (m, m), in place: plane rotations
    W (m, m) orthogonalise B's columns, so B W = U diag(sig) with U's columns B[:, q] / sig[q]
    and the input B = U diag(sig) Wᵀ. Accurate for small singular values (relative to |B|),
    unlike an eigen-decomposition of B Bᵀ, which squares the condition number."""
    m = B.shape[0]
    for a in range(m):
        for b in range(m):
            W[a, b] = 1.0 if a == b else 0.0
    for _ in range(60):
        rotated = False
        for p in range(m - 1):
            for q in range(p + 1, m):
                al, be, ga = 0.0, 0.0, 0.0
                for i in range(m):
                    al += B[i, p] * B[i, p]
                    be += B[i, q] * B[i, q]
                    ga += B[i, p] * B[i, q]
                if ga == 0.0 or abs(ga) <= 1e-15 * np.sqrt(al * be):
                    continue
                rotated = True
                zeta = (be - al) / (2.0 * ga)
                t = 1.0 / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                if zeta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for i in range(m):
                    bp, bq = B[i, p], B[i, q]
                    B[i, p] = c * bp - s * bq
                    B[i, q] = s * bp + c * bq
                    wp, wq = W[i, p], W[i, q]
                    W[i, p] = c * wp - s * wq
                    W[i, q] = s * wp + c * wq
        if not rotated:
            break
    for q in range(m):
        acc = 0.0
        for i in range(m):
            acc += B[i, q] * B[i, q]
        sig[q] = np.sqrt(acc)


@njit(**_JIT)
def _damped_svd_step(Jh, r, sig_floor, atol, eps, lam_max, lam2_lm, u, pull_to, mu, w) -> None:
    """u (n,) = Ĵ^{+λ} r from the SVD of Ĵ (mk, n) itself (not of Ĵ Ĵᵀ, which squares the
    condition number and blurs the rank decision): singular values at or below `sig_floor`
    (or atol) count as zero; λ² is Maciejewski-Klein's from the smallest kept one (0 above
    ε, rising to λ_max² as it falls to 0), or the Levenberg-Marquardt term if larger.

    Ĵ = [L 0] Hᵀ by Householder (`_householder_lq`), L = U Σ Wᵀ by Jacobi (`_jacobi_svd`), so
    Ĵ = U Σ (H [W; 0])ᵀ: a few microseconds for the level sizes here, where LAPACK's SVD
    costs 7-17 µs in call overhead. A level with more rows than columns (rare) uses LAPACK.
    With μ > 0 each kept singular direction v_q also pulls towards `pull_to` (n,), by
    μ_q = μ w / (w + σ_q²): u = Σ_q v_q (σ_q U_q·r + μ_q v_q·pull_to) / (σ_q² + λ² + μ_q)
    (`priority_step`)."""
    mk, n = Jh.shape
    if mk > n:
        _lapack_damped_svd_step(Jh, r, sig_floor, atol, eps, lam_max, lam2_lm, u, pull_to, mu, w)
        return
    A = Jh.copy()
    Hv = np.empty((mk, n))
    beta = np.empty(mk)
    _householder_lq(A, Hv, beta)
    B = np.empty((mk, mk))
    for a in range(mk):
        for b in range(mk):
            B[a, b] = A[a, b] if b <= a else 0.0
    W = np.empty((mk, mk))
    sig = np.empty(mk)
    _jacobi_svd(B, W, sig)
    smin = np.inf
    for q in range(mk):
        if sig[q] > sig_floor and sig[q] > atol:
            smin = min(smin, sig[q])
    lam2 = _mk_damping(smin, eps, lam_max, lam2_lm)
    ah = np.zeros(mk)  # the first mk coordinates of Hᵀ pull_to: v_q · pull_to = W_q · ah
    if mu > 0.0:
        t = pull_to.copy()
        for j in range(mk):
            _reflect(Hv, beta, j, t)
        for a in range(mk):
            ah[a] = t[a]
    # y = W z with z_q = σ_q / (σ_q² + λ²) (U_q · r) = (B_q · r) / (σ_q² + λ²) (B_q = σ_q U_q)
    y = np.zeros(mk)
    for q in range(mk):
        if not (sig[q] > sig_floor and sig[q] > atol):
            continue
        s2 = sig[q] * sig[q]
        mq = mu * w / (w + s2) if mu > 0.0 else 0.0
        z = 0.0
        for a in range(mk):
            z += B[a, q] * r[a] + mq * W[a, q] * ah[a]
        z /= s2 + lam2 + mq
        for a in range(mk):
            y[a] += W[a, q] * z
    # u = H_0 ... H_{mk-1} [y; 0]
    for i in range(n):
        u[i] = 0.0
    for a in range(mk):
        u[a] = y[a]
    for j in range(mk - 1, -1, -1):
        _reflect(Hv, beta, j, u)


@njit(**_INLINE)
def _reflect(Hv, beta, j, x) -> None:
    """x (n,) = H_j x in place, H_j = I - beta[j] v vᵀ the j-th reflector of `_householder_lq`
    on coordinates j.. (v = Hv[j, j:]); H_j is its own inverse."""
    if beta[j] == 0.0:
        return
    d = 0.0
    for i in range(j, x.shape[0]):
        d += Hv[j, i] * x[i]
    d *= beta[j]
    for i in range(j, x.shape[0]):
        x[i] -= d * Hv[j, i]


@njit(**_INLINE)
def _mk_damping(smin, eps, lam_max, lam2_lm) -> float:
    """λ²: Maciejewski-Klein's from the smallest kept singular value `smin` (inf: none), or
    the Levenberg-Marquardt term `lam2_lm` if larger."""
    lam2 = 0.0
    if eps > 0.0 and lam_max > 0.0 and smin < eps:
        ratio = smin / eps if np.isfinite(smin) else 0.0
        lam2 = lam_max * lam_max * (1.0 - ratio * ratio)
    return max(lam2, lam2_lm)


@njit(**_JIT)
def _lapack_damped_svd_step(
    Jh, r, sig_floor, atol, eps, lam_max, lam2_lm, u, pull_to, mu, w
) -> None:
    """`_damped_svd_step` through LAPACK's SVD, for a level with more rows than columns."""
    U, sig, Vt = np.linalg.svd(Jh, full_matrices=False)
    smin = np.inf
    for q in range(sig.shape[0]):
        if sig[q] > sig_floor and sig[q] > atol:
            smin = min(smin, sig[q])
    lam2 = _mk_damping(smin, eps, lam_max, lam2_lm)
    n = u.shape[0]
    u[:] = 0.0
    for q in range(sig.shape[0]):
        if not (sig[q] > sig_floor and sig[q] > atol):
            continue
        s2 = sig[q] * sig[q]
        mq = mu * w / (w + s2) if mu > 0.0 else 0.0
        z = 0.0
        for a in range(r.shape[0]):
            z += sig[q] * U[a, q] * r[a]
        for i in range(n):
            z += mq * Vt[q, i] * pull_to[i]
        z /= s2 + lam2 + mq
        for i in range(n):
            u[i] += z * Vt[q, i]


@njit(**_JIT)
def _clamped_step(
    theta, bounds, A, e, level_start, level_recruit, lm, pe, preserve, st, N, d, pull
) -> float:
    """The joint-limit clamping loop around `priority_step`: d (n,) = Δθ (unscaled unknowns)
    with θ + Δθ inside [lower, upper]. A column that would leave its range is clamped to the
    limit it crosses, removed from every level (its fixed motion stays in Δθ, so every level's
    compensation term sees it), and the step is solved again; at most `max_limit_loops` times;
    a final clip guarantees the range. A, e, pe and the step are in scaled unknowns (θ / vs);
    `pull` the levels' pull (`priority_step`). Returns the preservation step's size."""
    lower, upper, limited, vs, step_scale = bounds
    n = theta.shape[0]
    free = np.ones(n, dtype=np.bool_)
    start = np.zeros(n)
    ds = np.empty(n)
    size = priority_step(
        A, e, level_start, level_recruit, lm, free, start, pe, preserve, step_scale, st, N, ds, pull
    )
    any_limited = False
    for i in range(n):
        any_limited = any_limited or limited[i]
    if any_limited:
        for _ in range(int(st[S_LIMIT_LOOPS])):
            hit = False
            for i in range(n):
                new = theta[i] + ds[i] * vs[i]
                if limited[i] and free[i] and (new < lower[i] or new > upper[i]):
                    hit = True
                    free[i] = False
                    start[i] = (min(max(new, lower[i]), upper[i]) - theta[i]) / vs[i]
            if not hit:
                break
            size = priority_step(
                A,
                e,
                level_start,
                level_recruit,
                lm,
                free,
                start,
                pe,
                preserve,
                step_scale,
                st,
                N,
                ds,
                pull,
            )
    for i in range(n):
        if limited[i]:
            d[i] = min(max(theta[i] + ds[i] * vs[i], lower[i]), upper[i]) - theta[i]
        else:
            d[i] = ds[i] * vs[i]
    return size


@njit(**_INLINE)
def _offset_rotation(R0, theta, idx, out, X, w) -> None:
    """out (3, 3) = exp([ω]x) R0 with ω = theta[idx] (idx (3,)), the offset in the parent's
    frame; exactly R0 where ω is 0."""
    w[0], w[1], w[2] = theta[idx[0]], theta[idx[1]], theta[idx[2]]
    if w[0] == 0.0 and w[1] == 0.0 and w[2] == 0.0:
        out[:, :] = R0
        return
    exp_so3(w, X)
    _matmul3(X, R0, out)


@njit(**_INLINE)
def _rotation_between(Ra, Rb, in_parent, idx, out, X, w) -> None:
    """out[idx] (idx (3,)) = the rotation vector that turns Ra onto Rb: log(Rb Raᵀ), an offset
    in the parent's frame, if `in_parent`, else log(Raᵀ Rb), an increment about Ra's own axes;
    exactly 0 where Ra and Rb are equal."""
    same = True
    for a in range(3):
        for b in range(3):
            same = same and Ra[a, b] == Rb[a, b]
            if in_parent:
                X[a, b] = Rb[a, 0] * Ra[b, 0] + Rb[a, 1] * Ra[b, 1] + Rb[a, 2] * Ra[b, 2]
            else:
                X[a, b] = Ra[0, a] * Rb[0, b] + Ra[1, a] * Rb[1, b] + Ra[2, a] * Rb[2, b]
    if same:
        w[:] = 0.0
    else:
        log_so3(X, w)
    out[idx[0]], out[idx[1]], out[idx[2]] = w[0], w[1], w[2]


@njit(**_JIT)
def workspace(M, n, m_total, K, L):
    """The scratch arrays of `solve_frame` (allocated once per span, not per frame): FK R,
    p, R_par, ax_local; unknown axes and pivots; the stacked error e, Jacobian J and basis N;
    the preservation error pe and step d; per task the previous error and its steadiness; per
    level the error norm and its previous value; the free rows' R0, R_free, R_goal; 3x3 and
    3-vector temporaries; the pull's offset and the free rows' rotations of its target."""
    return (
        np.empty((M, 3, 3)),
        np.empty((M, 3)),
        np.empty((M, 3, 3)),
        np.empty((M, 3, 3)),
        np.empty((n, 3)),
        np.empty((n, 3)),
        np.empty(m_total),
        np.empty((m_total, n)),
        np.empty((m_total, n)),
        np.zeros(n),
        np.empty(n),
        np.full(K, np.inf),
        np.empty(K, dtype=np.bool_),
        np.empty(L),
        np.full(L, np.inf),
        np.empty((M, 3, 3)),
        np.empty((M, 3, 3)),
        np.empty((M, 3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty(3),
        np.zeros(n),
        np.empty((M, 3, 3)),
    )


@njit(**_JIT)
def solve_frame(
    f, theta, values, target, pull, bounds, plan, tasks, st, lm, hold, err, ws, probe
) -> int:
    """Iterate frame f from theta (n,) (updated in place) to the solution; err (K,) the final
    errors (clip units). `bounds`, `plan` and `tasks` are the tuples of arrays described in the
    module docstring (`Problem.kernel_args`). `values` (V,) the frame's solver values (scratch:
    the unknowns are written into it); `target` (n,) what joint-angle preservation pulls the
    unknowns towards; `pull` (pull_target (n,), pull_w (L,)) the pose the levels are pulled
    towards and each level's weight (`priority_step`; with zero weights, or S_PULL 0, no
    pull). Returns the iterations taken.

    A free row r (`free_rot`, its unknowns `free_idx[r]` (3,)) turns by rotation increments
    about its own axes; its local rotation is exp([ω]x) R0 with R0 its original channels' (from
    `values`) and ω the edit's offset in the parent's frame (a constant offset there adds no
    rotation to the joint's motion, which is what the smoothness rule measures); theta holds
    ω, `target` the preservation target's ω. Euler channels near gimbal lock would make a small
    rotation change a large channel change (and a channel offset a large rotation change): the
    increments have no such singularity.

    Halting: met (every task within tolerance), or stalled (no error changed by more than the
    variation tolerance and the last preservation step was below its tolerance), or the cap;
    a stalled or capped frame then polishes (up to `polish` more steps with no preservation, in
    which a level pushes only while every level above it is met and it is not a conflicting
    level that has stopped improving): this removes the second-order drift that lower levels
    and preservation leave in the higher ones.
    """
    lower, upper, vs = bounds[0], bounds[1], bounds[3]
    fk = plan[:5]
    fk_rot_col, fk_rot_axis = plan[2], plan[3]
    free_rot, free_idx, dof_col, dof_row, dof_slot, moves = plan[5:]
    task_row, task_m, row_start = tasks[0], tasks[3], tasks[4]
    task_level, level_start, level_recruit = tasks[5], tasks[6], tasks[7]
    M = plan[0].shape[0]
    n = theta.shape[0]
    K = task_row.shape[0]
    L = level_start.shape[0] - 1
    size = st[S_SIZE]
    tol, vtol, ptol = st[S_TOL] * size, st[S_VTOL] * size, st[S_PTOL]
    max_it, n_polish = int(st[S_MAX_IT]), int(st[S_POLISH])
    last = max_it + n_polish
    preserve = st[S_PRESERVE] > 0.0
    hold_gain = st[S_HOLD]
    R, p, R_par, ax_local, axis, pivot, e, J, N, pe, d = ws[:11]
    prev, steady, level_norm, prev_level, R0, R_free, R_goal, T, X, w, pull_to, R_pull = ws[11:]
    pull_target, pull_w = pull
    any_pull = False  # the frame's levels are pulled: a gain and a weight on some level
    for lv in range(pull_w.shape[0]):
        any_pull = any_pull or pull_w[lv] > 0.0
    any_pull = any_pull and st[S_PULL] > 0.0
    pe[:] = 0.0
    prev[:] = np.inf
    prev_level[:] = np.inf
    pres_size = 0.0
    polish = False
    polish_left = n_polish
    # Free rows: original rotation R0, current R_free = exp(ω) R0, preservation target R_goal.
    for r in range(M):
        if free_rot[r]:
            channel_rotation(values, fk_rot_col[r], fk_rot_axis[r], R0[r])
            _offset_rotation(R0[r], theta, free_idx[r], R_free[r], X, w)
            _offset_rotation(R0[r], target, free_idx[r], R_goal[r], X, w)
            if any_pull:
                _offset_rotation(R0[r], pull_target, free_idx[r], R_pull[r], X, w)
    it = 0
    while True:
        for i in range(n):
            if dof_slot[i] < 6:
                values[dof_col[i]] = theta[i]
        forward(values, fk, free_rot, R_free, R, p, R_par, ax_local)
        unknown_axes(dof_row, dof_slot, R, p, R_par, ax_local, axis, pivot)
        task_rows(f, R, p, axis, pivot, moves, dof_slot, tasks, e, J)
        met = True
        stalled = pres_size <= ptol
        for k in range(K):
            acc = 0.0
            for q in range(task_m[k]):
                acc += e[row_start[k] + q] ** 2
            err[k] = np.sqrt(acc)
            met = met and err[k] <= tol
            steady[k] = abs(err[k] - prev[k]) <= vtol
            stalled = stalled and steady[k]
            prev[k] = err[k]
        if it == 0 and probe > 0.0:
            worst = 0.0
            for k in range(K):
                worst = max(worst, err[k])
            if worst > probe:
                return -1
        stop = stalled or it >= max_it
        if polish:
            polish_left -= 1
        # Met is done once preservation has settled too: halting on the tasks alone would keep
        # whatever the redundant joints drifted to (the pose carried from the frame before),
        # and the edit would not return to the original where its goals ease out.
        settled = not preserve or polish or (it > 0 and pres_size <= ptol)
        fin = (met and settled) or (polish and (stalled or polish_left < 0)) or it == last
        fin = fin or (not polish and stop and n_polish == 0)
        if fin or n == 0:
            if hold_gain > 0.0 and preserve and n > 0:
                _held_offset(
                    theta, target, vs, free_rot, free_idx, R_free, R_goal, J, N, st, hold, X, w
                )
            for r in range(M):  # theta's ω of the free rows: exactly 0 where never turned
                if free_rot[r]:
                    _rotation_between(R0[r], R_free[r], True, free_idx[r], theta, X, w)
            return it
        if not polish and stop:
            polish = True
        # Error clamping, one factor per level (clamping never changes the weighting of a
        # level's compromise); while polishing, only levels below met levels push, and not a
        # conflicting level (unmet, no longer moving) below the top.
        for lv in range(L):
            level_norm[lv] = 0.0
        for k in range(K):
            level_norm[task_level[k]] = max(level_norm[task_level[k]], err[k])
        # Levenberg-Marquardt damping from the level's own error, switched on where the level's
        # error grew from one iteration to the next (an overshoot: at an unreachable goal the
        # step |e| / σ along a vanishing singular direction is huge and the iteration
        # oscillates), then kept and decaying over the following frames (see solve_span).
        for lv in range(L):
            if level_norm[lv] > prev_level[lv] + tol:
                lm[lv] = min(max(3.0 * lm[lv], st[S_LM]), 10.0)
            prev_level[lv] = level_norm[lv]
        above_met = True
        for lv in range(L):
            norm = level_norm[lv]
            factor = min(1.0, st[S_CLAMP] * size / max(norm, 1e-300))
            if polish:
                conflicting = lv > 0 and norm > tol
                for k in range(K):
                    if task_level[k] == lv:
                        conflicting = conflicting and steady[k]
                if not (above_met and not conflicting):
                    factor = 0.0
            for q in range(level_start[lv], level_start[lv + 1]):
                e[q] *= factor
            above_met = above_met and norm <= tol
        # Scaled unknowns: radians, and root translation in units of vs (see Problem).
        _scale_columns(J, vs)
        use_pe = preserve and not polish
        gain = st[S_PULL] if use_pe and any_pull else 0.0
        if use_pe:
            _preservation_error(theta, target, vs, free_rot, free_idx, R_free, R_goal, pe, X, w)
            if gain > 0.0:  # what the tasks are pulled by (priority_step)
                _preservation_error(
                    theta, pull_target, vs, free_rot, free_idx, R_free, R_pull, pull_to, X, w
                )
            if hold_gain > 0.0:  # the frame before's normal offset (_held_offset)
                for i in range(n):
                    pe[i] += hold[i]
        step_pull = (pull_to, gain, pull_w)
        pres_size = _clamped_step(
            theta, bounds, J, e, level_start, level_recruit, lm, pe, use_pe, st, N, d, step_pull
        )
        for i in range(n):
            if dof_slot[i] < 6:
                theta[i] = min(max(theta[i] + d[i], lower[i]), upper[i])
        for r in range(M):
            if free_rot[r]:
                i0, i1, i2 = free_idx[r, 0], free_idx[r, 1], free_idx[r, 2]
                if d[i0] != 0.0 or d[i1] != 0.0 or d[i2] != 0.0:
                    w[0], w[1], w[2] = d[i0], d[i1], d[i2]
                    exp_so3(w, X)
                    for a in range(3):
                        for b in range(3):
                            T[a, b] = (
                                R_free[r, a, 0] * X[0, b]
                                + R_free[r, a, 1] * X[1, b]
                                + R_free[r, a, 2] * X[2, b]
                            )
                    for a in range(3):
                        for b in range(3):
                            R_free[r, a, b] = T[a, b]
        it += 1


@njit(**_INLINE)
def _scale_columns(J, vs) -> None:
    """J (m, n) in scaled unknowns: each column i times vs[i]."""
    for q in range(J.shape[0]):
        for i in range(J.shape[1]):
            J[q, i] *= vs[i]


@njit(**_INLINE)
def _preservation_error(theta, target, vs, free_rot, free_idx, R_free, R_goal, out, X, w) -> None:
    """out (n,) = what preservation pulls by, in scaled unknowns: (target - theta) / vs, and for
    a free row the increment that turns R_free onto R_goal."""
    for i in range(theta.shape[0]):
        out[i] = (target[i] - theta[i]) / vs[i]
    for r in range(free_rot.shape[0]):
        if free_rot[r]:
            _rotation_between(R_free[r], R_goal[r], False, free_idx[r], out, X, w)


@njit(**_JIT)
def _held_offset(theta, target, vs, free_rot, free_idx, R_free, R_goal, J, N, st, hold, X, w):
    """hold (n,) = -S_HOLD x the normal part of the frame's final preservation error: of
    pe = target - theta (scaled unknowns; a free row's the increment turning R_free onto R_goal)
    the part in the span of the task rows J (m_total, n) (unscaled on entry, scaled here in
    place), which no preservation step can reduce, blended into `hold` as carried so far (the
    new one's share S_HOLD_BLEND). The next frame of the span adds it to its preservation
    error at every iteration (see solve_span)."""
    n = theta.shape[0]
    m_total = J.shape[0]
    v = np.empty(n)
    _preservation_error(theta, target, vs, free_rot, free_idx, R_free, R_goal, v, X, w)
    _scale_columns(J, vs)
    u = v.copy()  # its part in the null space of every row
    atol = st[S_ATOL]
    if not _null_part_gram(J, u, _GRAM_FLOOR, atol):
        count = _basis(J, 0, m_total, N, st[S_RTOL], atol, 0)
        _project_out(N, count, u)
    # Blended with the offset carried so far: where the rows pin the pose the offset is the
    # tasks' and the blend lags it by a fraction of a frame's change; where they do not (an
    # unmet level's rows, its damped step lets preservation through), the pose follows the held
    # offset and the offset measured flips its sign: held whole, a period-2 oscillation that
    # only decays by 1 - 2 x the blend a frame (SolverSettings.hold_blend, docs/solver.md).
    gain, blend = st[S_HOLD], st[S_HOLD_BLEND]
    for i in range(n):
        hold[i] = (1.0 - blend) * hold[i] - blend * gain * (v[i] - u[i])


@njit(**_JIT)
def solve_span(
    frames,
    carry,
    lm,
    hold,
    seen,
    target,
    pull_target,
    pull_w,
    follow,
    base_values,
    theta0,
    bounds,
    plan,
    tasks,
    st,
    out_theta,
    out_err,
    out_iter,
) -> None:
    """Solve `frames` (k,) in order by continuation, `frames` being rows of the per-frame
    arrays (theta0, base_values, the goal tracks: one row per active frame, consecutive frames
    of a run in consecutive rows): frame f starts from its base + carry (clipped into the
    limits), carry (n,) being what the frame before added to its own base (zeros at a run's
    first frame: the base itself). Updated in place: carry; `lm` (L,), each level's
    Levenberg-Marquardt factor (× 0.9 at each frame); `seen` (1,), the frame before's largest
    final task error (what the probe measures a start against). `target` (k, n) the
    preservation target of each frame; `pull_target` (k, n) and `pull_w` (k, L) what the levels
    are pulled towards and by (`solve_frame`, `priority_step`; zero weights: no pull); a
    frame's base is θ_orig[f] + follow × (target - θ_orig[f]): with `follow` 1 (the final pass)
    the carried edit is relative to the smoothed target, so the start moves with it; with 0
    relative to the original pose. Results in out_theta (k, n), out_err (k, K), out_iter (k,)."""
    lower, upper = bounds[0], bounds[1]
    task_row, task_level, level_start = tasks[0], tasks[5], tasks[6]
    n = theta0.shape[1]
    K = task_row.shape[0]
    L = level_start.shape[0] - 1
    theta = np.empty(n)
    values = np.empty(base_values.shape[1])
    err = np.empty(K)
    M = plan[0].shape[0]
    ws = workspace(M, n, level_start[L], K, L)
    # Start evaluations: the errors of a pose, no iteration.
    st_eval = st.copy()
    st_eval[S_MAX_IT] = 0.0
    st_eval[S_POLISH] = 0.0
    st_eval[S_HOLD] = 0.0
    zero_target = np.zeros(n)
    lm_eval = np.zeros(L)
    hold_eval = np.zeros(n)
    warm_err = np.zeros(L)
    cold_err = np.zeros(L)
    margin = 0.05 * st[S_SIZE]
    tol = st[S_TOL] * st[S_SIZE]
    base = np.empty(n)
    for j in range(frames.shape[0]):
        f = frames[j]
        lm *= 0.9  # decays over ~10 frames: 0.5 let jump's hips bump where it re-triggered
        warm = False
        for i in range(n):
            warm = warm or carry[i] != 0.0
        # Continuation: the frame starts from the edit carried from the frame before, unless
        # that start misses some task by more than the margin beyond the frame before's own
        # largest final error (the probe; a conflict that misses on every frame does not fire
        # it) and the base pose fits this frame far better (a cut in the clip, or frames far
        # apart): then the frame starts from its base, as a run's first frame does.
        for i in range(n):
            base[i] = theta0[f, i] + follow * (target[j, i] - theta0[f, i])
        _start(theta, base, carry, lower, upper)
        values[:] = base_values[f]
        probe = margin + seen[0] if warm else 0.0
        pull = (pull_target[j], pull_w[j])
        it = solve_frame(
            f, theta, values, target[j], pull, bounds, plan, tasks, st, lm, hold, err, ws, probe
        )
        if it < 0:  # the warm start misses by the margin: compare the base pose's fit
            _level_max(err, task_level, warm_err)
            _start(theta, base, zero_target, lower, upper)
            values[:] = base_values[f]
            solve_frame(
                f,
                theta,
                values,
                zero_target,
                (zero_target, lm_eval),
                bounds,
                plan,
                tasks,
                st_eval,
                lm_eval,
                hold_eval,
                err,
                ws,
                0.0,
            )
            _level_max(err, task_level, cold_err)
            cold = False
            above_ok = True
            for lv in range(L):
                if above_ok and cold_err[lv] < warm_err[lv] - margin:
                    cold = True
                above_ok = above_ok and cold_err[lv] <= warm_err[lv] + tol
            if cold:
                carry[:] = 0.0
                hold[:] = 0.0
            _start(theta, base, carry, lower, upper)
            values[:] = base_values[f]
            it = solve_frame(
                f, theta, values, target[j], pull, bounds, plan, tasks, st, lm, hold, err, ws, 0.0
            )
        for i in range(n):
            out_theta[j, i] = theta[i]
            carry[i] = theta[i] - base[i]
        seen[0] = 0.0
        for k in range(K):
            seen[0] = max(seen[0], err[k])
        out_err[j] = err
        out_iter[j] = it


@njit(**_INLINE)
def _start(theta, theta0, carry, lower, upper) -> None:
    """theta (n,) = theta0 + carry clipped into [lower, upper]."""
    for i in range(theta.shape[0]):
        theta[i] = min(max(theta0[i] + carry[i], lower[i]), upper[i])


@njit(**_INLINE)
def _level_max(err, task_level, out) -> None:
    """out (L,) = the largest error err (K,) of each level."""
    out[:] = 0.0
    for k in range(err.shape[0]):
        out[task_level[k]] = max(out[task_level[k]], err[k])


def warm_up(in_subprocess: bool = False) -> None:
    """Compile the kernels, or load them from Numba's cache, by solving a tiny problem through
    the same calls (and so the same argument types) as every real solve. The first solve after
    an install compiles (about a minute); later processes load from the cache (about 0.4 s).
    `defmove apply` calls this before it times the solve.

    Compiling holds the GIL the whole time: with `in_subprocess` the compile (if any) happens in
    a child process first, so that a caller's other threads (the editor's UI) keep running,
    and this process then only loads the cache."""
    global _warm
    if _warm:  # once per process: the kernels stay loaded
        return
    if in_subprocess:
        import subprocess
        import sys

        code = "from solver.ik import kernels; kernels.warm_up()"
        child = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True)
        if child.returncode != 0:  # compiled here instead (holding the GIL): say why
            import logging

            logging.getLogger(__name__).warning(
                "the kernels' compile in a child process failed (%s): compiling here",
                child.stderr.decode(errors="replace").strip().splitlines()[-1:],
            )
    from solver.ik.warmup import solve_tiny_problem  # the problem needs the set model

    solve_tiny_problem()
    _warm = True


_warm = False  # warm_up has run in this process


@njit(**_JIT)
def _euler_from_matrix(R, i, j, k, ref, out) -> None:
    """out (3,) the intrinsic Euler angles (radians) about axes i, j, k (distinct) of R (3, 3)
    = R_i(a) R_j(b) R_k(c), of the two triples the one nearer `ref` (3,) (sum of |differences|),
    each angle unwrapped to within pi of ref; at gimbal lock (|cos b| < 1e-7) c is ref's and a
    is solved for it (solver.rotations.matrix_to_euler with a reference, the same rules)."""
    s = 1.0 if (j - i) % 3 == 1 else -1.0
    b = np.arctan2(s * R[i, k], np.sqrt(R[i, i] * R[i, i] + R[i, j] * R[i, j]))
    if abs(np.cos(b)) < 1e-7:
        c = ref[2]
        # R_i(a) = R R_k(c)ᵀ R_j(b)ᵀ: a from its column j.
        Ek = np.empty((3, 3))
        Ej = np.empty((3, 3))
        X = np.empty((3, 3))
        _elementary(k, c, Ek)
        _elementary(j, b, Ej)
        for p in range(3):
            for q in range(3):
                X[p, q] = R[p, 0] * Ek[q, 0] + R[p, 1] * Ek[q, 1] + R[p, 2] * Ek[q, 2]
        jj = (i + 1) % 3
        kk = (i + 2) % 3
        cj = X[jj, 0] * Ej[jj, 0] + X[jj, 1] * Ej[jj, 1] + X[jj, 2] * Ej[jj, 2]
        ck = X[kk, 0] * Ej[jj, 0] + X[kk, 1] * Ej[jj, 1] + X[kk, 2] * Ej[jj, 2]
        a = np.arctan2(ck, cj)
    else:
        a = np.arctan2(-s * R[j, k], R[k, k])
        c = np.arctan2(-s * R[i, j], R[i, i])
    first0, first1, first2 = a, b, c
    second0, second1, second2 = a + np.pi, np.pi - b, c + np.pi
    two_pi = 2.0 * np.pi
    f0 = first0 - two_pi * np.rint((first0 - ref[0]) / two_pi)
    f1 = first1 - two_pi * np.rint((first1 - ref[1]) / two_pi)
    f2 = first2 - two_pi * np.rint((first2 - ref[2]) / two_pi)
    g0 = second0 - two_pi * np.rint((second0 - ref[0]) / two_pi)
    g1 = second1 - two_pi * np.rint((second1 - ref[1]) / two_pi)
    g2 = second2 - two_pi * np.rint((second2 - ref[2]) / two_pi)
    da = abs(f0 - ref[0]) + abs(f1 - ref[1]) + abs(f2 - ref[2])
    db = abs(g0 - ref[0]) + abs(g1 - ref[1]) + abs(g2 - ref[2])
    if db < da:
        out[0], out[1], out[2] = g0, g1, g2
    else:
        out[0], out[1], out[2] = f0, f1, f2


@njit(**_JIT)
def free_row_offsets(start_values, original_values, rot_col, rot_axis, free_rot, free_idx, theta):
    """theta[free_idx[r]] (in place) = ω of each free row r of a pose: log(R R0ᵀ), R the local
    rotation of its channels in `start_values` (V,) and R0 in `original_values` (V,), both
    solver values (radians, the pad last); rot_col / rot_axis (M, 3) the rows' rotation slots.
    Exactly 0 where the two rotations are equal. The inverse of write_back's free rows."""
    R = np.empty((3, 3))
    R0 = np.empty((3, 3))
    X = np.empty((3, 3))
    w = np.empty(3)
    for r in range(free_rot.shape[0]):
        if free_rot[r]:
            channel_rotation(start_values, rot_col[r], rot_axis[r], R)
            channel_rotation(original_values, rot_col[r], rot_axis[r], R0)
            _rotation_between(R0, R, True, free_idx[r], theta, X, w)


@njit(**_JIT)
def write_back(theta, theta0, cols, is_rot, free_cols, free_idx, free_axes, lower, upper, out):
    """The clip channels of solved frames, in place of out (k, C): on entry the frames'
    original channels (limits clamped), on return the solution. theta, theta0 (k, n) the solved
    unknowns and the frames' starts; cols (n,) their clip columns, is_rot (n,) rotation or
    position. An unknown left exactly at its start keeps its channel's original value. Free
    rows g (free_cols (G, 3) their clip columns, free_idx (G, 3) their unknowns ω, free_axes
    (G, 3) their axis order): exp([ω]x) R0, R0 their original rotation, written back as Euler
    angles in their own order nearest the original's (`_euler_from_matrix`); exactly the
    original where ω is 0. Every column then clamped into [lower, upper] (C,) (degrees / clip
    units; ±inf: none)."""
    k, n = theta.shape
    G = free_cols.shape[0]
    C = out.shape[1]
    ref = np.empty((G, 3))
    w = np.empty(3)
    W = np.empty((3, 3))
    R0 = np.empty((3, 3))
    E = np.empty((3, 3))
    T = np.empty((3, 3))
    R = np.empty((3, 3))
    ang = np.empty(3)
    res = np.empty(3)
    for f in range(k):
        for g in range(G):
            for a in range(3):
                ref[g, a] = out[f, free_cols[g, a]]
        for i in range(n):
            if theta[f, i] != theta0[f, i]:
                out[f, cols[i]] = np.degrees(theta[f, i]) if is_rot[i] else theta[f, i]
        for g in range(G):
            for a in range(3):
                out[f, free_cols[g, a]] = ref[g, a]
            for a in range(3):
                w[a] = theta[f, free_idx[g, a]]
            if w[0] == 0.0 and w[1] == 0.0 and w[2] == 0.0:
                continue
            for a in range(3):
                ang[a] = np.radians(ref[g, a])
            for p in range(3):
                for q in range(3):
                    R0[p, q] = 1.0 if p == q else 0.0
            for a in range(3):
                _elementary(free_axes[g, a], ang[a], E)
                _matmul3(R0, E, T)
                _copy3(T, R0)
            exp_so3(w, W)
            _matmul3(W, R0, R)
            _euler_from_matrix(R, free_axes[g, 0], free_axes[g, 1], free_axes[g, 2], ang, res)
            for a in range(3):
                out[f, free_cols[g, a]] = np.degrees(res[a])
        for c in range(C):
            out[f, c] = min(max(out[f, c], lower[c]), upper[c])


@njit(**_INLINE)
def euler_rotation(channels, f, cols, axes, out, E, T) -> None:
    """out (3, 3) = the local rotation of frame f's Euler channels (degrees) `cols` (3,) about
    `axes` (3,), intrinsic in that order (-1: no more slots); E, T (3, 3) scratch."""
    for a in range(3):
        for b in range(3):
            out[a, b] = 1.0 if a == b else 0.0
    for sl in range(3):
        c = cols[sl]
        if c < 0:
            break
        _elementary(axes[sl], np.radians(channels[f, c]), E)
        _matmul3(out, E, T)
        _copy3(T, out)


@njit(**_JIT)
def pose_frames(channels, parent, offset, rot_col, rot_axis, pos_col, wanted, R_out, p_out):
    """Batched FK of clip channels (F, C) (degrees, clip units): world rotations R_out (F, J,
    3, 3) and origins p_out (F, J, 3) of the `wanted` (J,) joints (the others untouched), in
    topological order (`parent` (J,), -1 for a root). A joint's local transform is its
    translation (`offset` (J, 3), each component replaced by the channel `pos_col` (J, 3)
    where >= 0) and its rotation channels rot_col (J, 3) (-1: none) about rot_axis (J, 3), as
    intrinsic rotations in that order (solver.kinematics.forward_kinematics)."""
    F = channels.shape[0]
    J = parent.shape[0]
    E, Q, T, t = _transform_scratch()
    for f in range(F):
        for j in range(J):
            if not wanted[j]:
                continue
            euler_rotation(channels, f, rot_col[j], rot_axis[j], Q, E, T)
            for a in range(3):
                c = pos_col[j, a]
                t[a] = offset[j, a] if c < 0 else channels[f, c]
            par = parent[j]
            if par < 0:
                for a in range(3):
                    for b in range(3):
                        R_out[f, j, a, b] = Q[a, b]
                    p_out[f, j, a] = t[a]
            else:
                for a in range(3):
                    for b in range(3):
                        R_out[f, j, a, b] = (
                            R_out[f, par, a, 0] * Q[0, b]
                            + R_out[f, par, a, 1] * Q[1, b]
                            + R_out[f, par, a, 2] * Q[2, b]
                        )
                    p_out[f, j, a] = (
                        p_out[f, par, a]
                        + R_out[f, par, a, 0] * t[0]
                        + R_out[f, par, a, 1] * t[1]
                        + R_out[f, par, a, 2] * t[2]
                    )
