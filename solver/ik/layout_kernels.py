"""The FK plan's index arrays, compiled: which joints a problem evaluates, in which rows, and
how each unknown moves them (solver.ik.problem.FKPlan.build).

All integer bookkeeping over a skeleton of J joints and C channels (tens of each): in numpy it
was some sixty small calls, most of a one-frame solve's preparation after the goal tracks;
here it is one call. Loaded by `solver.ik.kernels.warm_up` (its tiny problem builds a plan).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_JIT = {"cache": True, "nogil": True}


@njit(**_JIT)
def fk_plan_arrays(
    parents,
    offsets,
    slot_cols,
    slot_axes,
    position_columns,
    channel_joint,
    channel_is_rotation,
    channel_axis,
    columns,
    needed,
    limited,
):
    """The FK plan's arrays for the unknown clip `columns` (n,) (sorted, distinct) of a skeleton
    (`parents` (J,), `offsets` (J, 3), its rotation slots `slot_cols` / `slot_axes` (J, 3) (-1 /
    0 where a joint has fewer rotation channels), `position_columns` (J, 3) (-1: none), and per
    channel (C,) `channel_joint`, `channel_is_rotation`, `channel_axis`), the `needed` (J,)
    joints (effectors, goal frames), and the `limited` (C + 1,) clip columns (the last, the pad
    column C, never limited).

    Returns (ok, joints (M,), row (J,), parent (M,), offset (M, 3), rot_col (M, 3), rot_axis
    (M, 3), pos_col (M, 3), dof_row (n,), dof_slot (n,), moves (M, n), free_rot (M,), free_idx
    (M, 3)), as solver.ik.problem.FKPlan describes them; ok False where an unknown is a
    position channel of a joint that is not a root (the plan is then refused)."""
    J = parents.shape[0]
    n = columns.shape[0]
    pad = channel_joint.shape[0]
    dof_joint = np.empty(n, dtype=np.int64)
    ok = True
    for i in range(n):
        dof_joint[i] = channel_joint[columns[i]]
        if not channel_is_rotation[columns[i]] and parents[dof_joint[i]] >= 0:
            ok = False
    # The evaluated joints: the needed ones, the unknowns' joints, and all their ancestors, in
    # skeleton (topological) order.
    need = np.zeros(J, dtype=np.bool_)
    for j0 in range(J + n):
        j = j0 if j0 < J else dof_joint[j0 - J]
        if j0 < J and not needed[j0]:
            continue
        while j >= 0 and not need[j]:
            need[j] = True
            j = parents[j]
    M = 0
    for j in range(J):
        M += need[j]
    joints = np.empty(M, dtype=np.int64)
    row = np.full(J, -1, dtype=np.int64)
    r = 0
    for j in range(J):
        if need[j]:
            joints[r] = j
            row[j] = r
            r += 1
    parent = np.empty(M, dtype=np.int64)
    offset = np.empty((M, 3))
    rot_col = np.empty((M, 3), dtype=np.int64)
    rot_axis = np.empty((M, 3), dtype=np.int64)
    pos_col = np.empty((M, 3), dtype=np.int64)
    for r in range(M):
        j = joints[r]
        parent[r] = -1 if parents[j] < 0 else row[parents[j]]
        for a in range(3):
            offset[r, a] = offsets[j, a]
            rot_col[r, a] = pad if slot_cols[j, a] < 0 else slot_cols[j, a]
            rot_axis[r, a] = slot_axes[j, a]
            pos_col[r, a] = position_columns[j, a]
    # A rotation unknown's slot is its place in its joint's rotation order (0-2); a root
    # position unknown's is 3 + its axis.
    position = np.full(pad + 1, -1, dtype=np.int64)  # clip column -> unknown, -1: none
    dof_row = np.empty(n, dtype=np.int64)
    dof_slot = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = columns[i]
        position[c] = i
        dof_row[i] = row[dof_joint[i]]
        dof_slot[i] = 3 + channel_axis[c]
        if channel_is_rotation[c]:
            for a in range(3):
                if slot_cols[dof_joint[i], a] == c:
                    dof_slot[i] = a
                    break
    # Free rows: three rotation channels, all unknowns, none limited; their unknowns' slots
    # are 6-8 (a rotation increment about the joint's own axes).
    free_rot = np.zeros(M, dtype=np.bool_)
    free_idx = np.zeros((M, 3), dtype=np.int64)
    for r in range(M):
        free = True
        for a in range(3):
            c = slot_cols[joints[r], a]
            free = free and c >= 0 and position[c] >= 0 and not limited[c]
        if free:
            free_rot[r] = True
            for a in range(3):
                free_idx[r, a] = position[slot_cols[joints[r], a]]
                dof_slot[free_idx[r, a]] = 6 + a
    # moves[r, i]: unknown i's joint is row r's joint or one of its ancestors.
    moves = np.zeros((M, n), dtype=np.bool_)
    for r in range(M):
        if parent[r] >= 0:
            moves[r] = moves[parent[r]]
        for i in range(n):
            if dof_row[i] == r:
                moves[r, i] = True
    return (
        ok,
        joints,
        row,
        parent,
        offset,
        rot_col,
        rot_axis,
        pos_col,
        dof_row,
        dof_slot,
        moves,
        free_rot,
        free_idx,
    )
