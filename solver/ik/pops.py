"""Where a pass's edit pops: the smoothness rule's excess on a window of frames, compiled.

The final pass pulls the levels the first pass left unmet towards its low-passed edit where that
pass pops (solver.ik.edit, `SolverSettings.pop_pull`); this finds those frames: per frame, the
largest over joints of what the edit adds to the joint's rotation change beyond the rule's bound
and the original's own jerk along the joint's chain, as `solver.ik.smoothness` measures it
(u_t = w_edit - w_orig, w_t = log(R_tᵀ R_{t+1}) in the parent's frame). A few microseconds a
frame, so that the solve can ask it of every piece of its first pass.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .kernels import euler_rotation, log_so3


@njit(cache=True, nogil=True)
def _steps(channels, j, slot_cols, slot_axes, w) -> None:
    """w (m - 1, 3) = log(R_tᵀ R_{t+1}) of joint j over frames (m,) of `channels` (m, C)."""
    m = channels.shape[0]
    scratch = np.empty((5, 3, 3))  # the rotations of frames t and t + 1, three temporaries
    Ra, Rb, E, T, D = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4]
    v = np.empty(3)
    euler_rotation(channels, 0, slot_cols[j], slot_axes[j], Ra, E, T)
    for t in range(m - 1):
        euler_rotation(channels, t + 1, slot_cols[j], slot_axes[j], Rb, E, T)
        for a in range(3):
            for b in range(3):
                D[a, b] = Ra[0, a] * Rb[0, b] + Ra[1, a] * Rb[1, b] + Ra[2, a] * Rb[2, b]
        log_so3(D, v)
        for a in range(3):
            w[t, a] = v[a]
            for b in range(3):
                Ra[a, b] = Rb[a, b]


@njit(cache=True, nogil=True)
def original_steps(original, slot_cols, slot_axes, parents, needed, wo, chain) -> None:
    """The original's side of the rule on m consecutive frames `original` (m, C): wo (J, m - 1,
    3) each joint's w_t, chain (J, m - 2) its |w_{t+1} - w_t| summed over the joint's chain.
    `slot_cols`, `slot_axes` (J, 3) the rotation slots (Skeleton.rotation_slots), `parents`
    (J,) in topological order; only the `needed` (J,) joints (the moved ones and their
    ancestors) are computed, the others left 0."""
    m = original.shape[0]
    J = parents.shape[0]
    w = np.empty((m - 1, 3))
    for j in range(J):
        p = parents[j]
        for t in range(m - 2):
            chain[j, t] = chain[p, t] if p >= 0 else 0.0
        if slot_cols[j, 0] < 0 or not needed[j]:
            wo[j] = 0.0
            continue
        _steps(original, j, slot_cols, slot_axes, w)
        for t in range(m - 1):
            for a in range(3):
                wo[j, t, a] = w[t, a]
        for t in range(m - 2):
            own = 0.0
            for a in range(3):
                d = w[t + 1, a] - w[t, a]
                own += d * d
            chain[j, t] += np.sqrt(own)


@njit(cache=True, nogil=True)
def pop_excess(edited, wo, chain, slot_cols, slot_axes, moved, bound, out) -> None:
    """out (k - 2,) radians: at row t (frames t..t+2), the largest over the `moved` (J,) joints
    of |u_{t+1} - u_t| - bound - chain[j, t], for k consecutive edited frames (k, C) whose
    original's `wo` (J, k - 1, 3) and `chain` (J, k - 2) come from `original_steps` (slices
    of them); `bound` radians. Negative where the rule holds; joints not moved add nothing."""
    k = edited.shape[0]
    out[:] = -np.inf
    if k < 3:
        return
    we = np.empty((k - 1, 3))
    for j in range(moved.shape[0]):
        if not moved[j] or slot_cols[j, 0] < 0:
            continue
        _steps(edited, j, slot_cols, slot_axes, we)
        for t in range(k - 2):
            add = 0.0
            for a in range(3):
                du = (we[t + 1, a] - wo[j, t + 1, a]) - (we[t, a] - wo[j, t, a])
                add += du * du
            out[t] = max(out[t], np.sqrt(add) - bound - chain[j, t])
