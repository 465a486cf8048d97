"""Channel-space kinematics for the solver: batched FK with channel axes, and point Jacobians.

The solver's unknowns are clip channel columns (`DofLayout.columns`, n of them): rotation
channels in radians, and root position channels in clip units. A joint's local rotation is its
rotation channels applied as intrinsic rotations in listed order (solver.rotations), so the world
axis of the k-th channel of joint a is

    axis = R_world[parent(a)] @ E_1 @ ... @ E_{k-1} @ e_k      (E_i: a's earlier channels)

and a point x fixed below a (or in a) moves by ``axis x (x - p_world[a])`` per radian. A position
channel of joint a moves a's origin along ``R_world[parent(a)] @ e_axis`` (the world axis for a
root). Everything is batched over a leading frame axis B.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from solver.rotations import AXIS_INDEX
from solver.skeleton import Skeleton


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class DofLayout:
    """Which channel columns are unknowns, and the FK plan for the joints that matter.

    Build with `DofLayout.build(skeleton, columns, joints)`. Arrays:
    - `columns` (n,) clip channel columns, the unknowns (sorted);
    - `dof_joint` (n,) joint of each unknown, `dof_rotation` (n,) bool;
    - `moves` (J, n) bool: unknown i moves joint j's frame (its joint is j or an ancestor of j);
    - `fk_joints` (M,) the joints evaluated (closed under ancestors, topological order).
    """

    skeleton: Skeleton
    columns: np.ndarray
    dof_joint: np.ndarray
    dof_rotation: np.ndarray
    moves: np.ndarray
    fk_joints: np.ndarray
    # FK plan (private): slot columns/axis generators per evaluated joint, depth groups.
    _slot_cols: np.ndarray  # (M, 3) clip column of each rotation slot, C (a zero pad) if none
    _slot_entries: np.ndarray  # (5, 3, M) flat 3x3 indices of 1, cos, cos, -sin, sin per slot
    _slot_axis: np.ndarray  # (M, 3) axis index of each slot (0 for padding)
    _pos_cols: np.ndarray  # (M, 3) position channel column or C (pad)
    _has_pos: np.ndarray  # (M, 3) bool
    _groups: tuple[tuple[np.ndarray, np.ndarray], ...]  # per depth: (rows, parent rows or -1)
    _dof_row: np.ndarray  # (n,) evaluated-joint row of each unknown's joint
    _dof_slot: np.ndarray  # (n,) rotation slot, or position axis for a position unknown
    # Constant parts of `evaluate`, built once (evaluate runs every iteration).
    _E_ones: np.ndarray  # (3, 1, M, 9) the 1 entries of each slot's elementary rotation
    _ax0: np.ndarray  # (M, 3) first slot's axis in the parent's frame
    _t_offsets: np.ndarray  # (1, M, 3) joint offsets
    _axis_flat: np.ndarray  # (3, n_rot) flat (M, 3, 3) indices: rotation unknowns' world axes
    _pos_axis_flat: np.ndarray  # (3, n_pos) flat (M, 3, 3) indices into R_par: position axes
    _pivot_flat: np.ndarray  # (3, n) flat (M, 3) indices: each unknown's joint origin

    @staticmethod
    def build(skeleton: Skeleton, columns: np.ndarray, joints: np.ndarray) -> DofLayout:
        """Layout for unknown `columns` (clip columns) and the `joints` whose world frames are
        needed (effectors, goal frames); the unknowns' joints are always evaluated."""
        columns = np.unique(np.asarray(columns, dtype=np.int64))
        C = skeleton.n_channels
        dof_joint = skeleton.channel_joint[columns] if columns.size else np.zeros(0, np.int64)
        dof_rot = skeleton.channel_is_rotation[columns]
        if np.any((~dof_rot) & (skeleton.parents[dof_joint] >= 0)):
            raise ValueError("only root position channels can be unknowns")
        need = np.zeros(skeleton.n_joints, dtype=bool)
        for j in {*map(int, np.asarray(joints).ravel()), *map(int, dof_joint)}:
            need[list(skeleton.chain(j))] = True
        fk = np.flatnonzero(need)
        row = np.full(skeleton.n_joints, -1, dtype=np.int64)
        row[fk] = np.arange(fk.size)
        M = fk.size
        slot_cols = np.full((M, 3), C, dtype=np.int64)
        slot_axis = np.zeros((M, 3), dtype=np.int64)
        for r, j in enumerate(fk):
            order, cols = skeleton.rotation_order[j], skeleton.rotation_columns[j]
            for s, (letter, col) in enumerate(zip(order, cols, strict=True)):
                slot_cols[r, s] = col
                slot_axis[r, s] = AXIS_INDEX[letter]
        entries = np.zeros((5, 3, M), dtype=np.int64)
        for r in range(M):
            for sl in range(3):
                # A padding slot reads the zero pad column: the identity whatever its axis.
                i = int(slot_axis[r, sl])
                j, k = (i + 1) % 3, (i + 2) % 3
                entries[:, sl, r] = (4 * i, 4 * j, 4 * k, 3 * j + k, 3 * k + j)
        pos = skeleton.position_columns[fk]
        has_pos = pos >= 0
        depth = np.array([skeleton.depth(int(j)) for j in fk])
        groups = []
        for d in range(int(depth.max(initial=-1)) + 1):
            rows = np.flatnonzero(depth == d)
            par = skeleton.parents[fk[rows]]
            groups.append((rows, np.where(par < 0, -1, row[par])))
        moves = np.zeros((skeleton.n_joints, columns.size), dtype=bool)
        for i, a in enumerate(dof_joint):
            moves[[a, *skeleton.descendants(int(a))], i] = True
        dof_slot = np.zeros(columns.size, dtype=np.int64)
        for i, (c, a) in enumerate(zip(columns, dof_joint, strict=True)):
            if dof_rot[i]:
                dof_slot[i] = skeleton.rotation_columns[a].index(int(c))
            else:
                dof_slot[i] = skeleton.channel_axis[c]
        e_ones = np.zeros((3, 1, M, 9))
        e_ones[np.arange(3)[:, None], 0, np.arange(M)[None, :], entries[0]] = 1.0
        rows_d, i3 = row[dof_joint], np.arange(3)[:, None]
        # World axis i of a rotation unknown: component i of column `slot` of (M, 3, 3) row r.
        axis_flat = rows_d[dof_rot] * 9 + i3 * 3 + dof_slot[dof_rot]
        pos_axis_flat = rows_d[~dof_rot] * 9 + i3 * 3 + dof_slot[~dof_rot]
        return DofLayout(
            skeleton=skeleton,
            columns=_frozen(columns),
            dof_joint=_frozen(np.asarray(dof_joint, dtype=np.int64)),
            dof_rotation=_frozen(np.asarray(dof_rot, dtype=bool)),
            moves=_frozen(moves),
            fk_joints=_frozen(fk),
            _slot_cols=slot_cols,
            _slot_entries=entries,
            _slot_axis=slot_axis,
            _pos_cols=np.where(has_pos, pos, C),
            _has_pos=has_pos,
            _groups=tuple(groups),
            _dof_row=row[dof_joint],
            _dof_slot=dof_slot,
            _E_ones=e_ones,
            _ax0=np.eye(3)[slot_axis[:, 0]],
            _t_offsets=np.asarray(skeleton.offsets[fk], dtype=float)[None],
            _axis_flat=axis_flat,
            _pos_axis_flat=pos_axis_flat,
            _pivot_flat=rows_d * 3 + i3,
        )

    @property
    def n(self) -> int:
        return int(self.columns.size)

    def row(self, joint: int) -> int:
        """Row of `joint` in `ChannelKinematics` arrays (the joint must be evaluated)."""
        r = np.flatnonzero(self.fk_joints == joint)
        if r.size == 0:
            raise KeyError(f"joint {joint} is not evaluated by this layout")
        return int(r[0])


def solver_channels(skeleton: Skeleton, channels_deg: np.ndarray) -> np.ndarray:
    """(B, C) clip channels (degrees) -> (B, C + 1) solver values: rotations in radians,
    positions unchanged, plus a zero pad column (index C) used for missing slots."""
    B = channels_deg.shape[0]
    out = np.zeros((B, skeleton.n_channels + 1))
    out[:, :-1] = channels_deg
    rot = np.flatnonzero(skeleton.channel_is_rotation)
    out[:, rot] = np.radians(out[:, rot])
    return out


@dataclass(frozen=True, eq=False)
class ChannelKinematics:
    """FK of the evaluated joints on B frames, with the unknowns' world axes.

    `R` (B, M, 3, 3) and `p` (B, M, 3): world rotation and origin of `layout.fk_joints`;
    `axis` (B, n, 3) world direction of each unknown; `pivot` (B, n, 3) origin of its joint.
    `_Ar` (B, 3, n) rotation axes (zero on position unknowns) and `_D` (B, 3, n) the constant
    part, so the Jacobian of a world point x is ``-skew(x) @ _Ar - _D`` (masked).
    """

    layout: DofLayout
    R: np.ndarray
    p: np.ndarray
    axis: np.ndarray
    pivot: np.ndarray
    _Ar: np.ndarray
    _D: np.ndarray

    def point(self, joint: int, local: np.ndarray) -> np.ndarray:
        """World position (B, 3) of the point `local` ((3,) or (B, 3)) fixed in `joint`."""
        r = self.layout.row(joint)
        local = np.asarray(local, dtype=float)
        if local.ndim == 1:
            return self.p[:, r] + self.R[:, r] @ local
        return self.p[:, r] + (self.R[:, r] @ local[:, :, None])[:, :, 0]

    def point_jacobian(self, joint: int, x_world: np.ndarray) -> np.ndarray:
        """(B, 3, n) Jacobian of the world point `x_world` (B, 3) fixed in `joint` with respect
        to the unknowns (radians / clip units); zero for unknowns that do not move `joint`."""
        cols, Jm = self.point_jacobian_columns(joint, x_world)
        if cols is None:
            return Jm
        J = np.zeros(self._Ar.shape)
        J[:, :, cols] = Jm
        return J

    def point_jacobian_columns(
        self, joint: int, x_world: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """`point_jacobian` on the unknowns that move `joint` only: (their indices (k,), or
        None for all n; the Jacobian's columns (B, 3, k)); the other columns are zero."""
        # -skew(x) @ Ar = Ar x x, column by column, without forming skew(x); only on the
        # columns that move the joint (a chain is a fraction of the unknowns).
        x, moves = x_world[:, :, None], self.layout.moves[joint]
        cols = None if moves.all() else np.flatnonzero(moves)
        a, D = (self._Ar, self._D) if cols is None else (self._Ar[:, :, cols], self._D[:, :, cols])
        Jm = np.empty(a.shape)
        Jm[:, 0] = x[:, 2] * a[:, 1] - x[:, 1] * a[:, 2]
        Jm[:, 1] = x[:, 0] * a[:, 2] - x[:, 2] * a[:, 0]
        Jm[:, 2] = x[:, 1] * a[:, 0] - x[:, 0] * a[:, 1]
        Jm -= D
        return cols, Jm


def evaluate(layout: DofLayout, values: np.ndarray) -> ChannelKinematics:
    """Batched FK for solver values (B, C + 1) (see `solver_channels`)."""
    B = values.shape[0]
    ang = values[:, layout._slot_cols].transpose(2, 0, 1)  # (3 slots, B, M)
    M = layout.fk_joints.size
    # Elementary rotations about each slot's axis i: 1 at (i, i), cos at (j, j) and (k, k),
    # -sin at (j, k), sin at (k, j) with j, k the next axes (padding slots: the identity).
    s, c = np.sin(ang), np.cos(ang)
    E = np.empty((3, B, M, 9))
    E[...] = layout._E_ones  # the 1 entries and the zeros, from the plan
    _, jj, kk, jk, kj = layout._slot_entries  # each (3, M) flat indices into the 3x3
    sl, jt = np.arange(3)[:, None], np.arange(M)[None, :]
    E[sl, :, jt, jj] = c.transpose(0, 2, 1)
    E[sl, :, jt, kk] = c.transpose(0, 2, 1)
    E[sl, :, jt, jk] = -s.transpose(0, 2, 1)
    E[sl, :, jt, kj] = s.transpose(0, 2, 1)
    E = E.reshape(3, B, M, 3, 3)
    Q1 = E[0]
    Q2 = Q1 @ E[1]
    R_local = Q2 @ E[2]  # (B, M, 3, 3)
    # Slot axes in the parent's frame: after the slots before them.
    ax_local = np.empty((B, M, 3, 3))  # [..., :, slot]
    eye = np.eye(3)
    ax_local[..., 0] = layout._ax0
    jt1 = np.arange(M)
    ax_local[..., 1] = Q1[:, jt1, :, layout._slot_axis[:, 1]].transpose(1, 0, 2)
    ax_local[..., 2] = Q2[:, jt1, :, layout._slot_axis[:, 2]].transpose(1, 0, 2)
    # C-contiguous on purpose: einsum's summation order (its rounding) follows the layout.
    t_local = np.empty((B, M, 3))
    t_local[...] = layout._t_offsets
    if layout._has_pos.any():
        t_local[:, layout._has_pos] = values[:, layout._pos_cols[layout._has_pos]]
    R = np.empty((B, M, 3, 3))
    p = np.empty((B, M, 3))
    R_par = np.empty((B, M, 3, 3))
    for rows, par in layout._groups:
        if par[0] < 0:  # roots (depth 0)
            R_par[:, rows] = eye
            R[:, rows] = R_local[:, rows]
            p[:, rows] = t_local[:, rows]
        else:
            Rp = R[:, par]
            R_par[:, rows] = Rp
            R[:, rows] = Rp @ R_local[:, rows]
            p[:, rows] = p[:, par] + np.einsum("bkij,bkj->bki", Rp, t_local[:, rows])
    ax_world = R_par @ ax_local  # (B, M, 3, slot)
    # The unknowns' axes and pivots gathered straight into (B, 3, n), the layout the Jacobian
    # products read (one flat gather each instead of a gather, a transpose and a scatter).
    rot = layout.dof_rotation
    if rot.all():
        a = ax_world.reshape(B, -1)[:, layout._axis_flat]
    else:
        a = np.empty((B, 3, layout.n))
        a[:, :, rot] = ax_world.reshape(B, -1)[:, layout._axis_flat]
        a[:, :, ~rot] = R_par.reshape(B, -1)[:, layout._pos_axis_flat]
    q = p.reshape(B, -1)[:, layout._pivot_flat]  # (B, 3, n)
    # Jacobian pieces: rotation unknown i: axis_i x (x - pivot_i) = -skew(x) axis_i - axis_i x
    # pivot_i; position unknown: axis_i.
    D = np.empty((B, 3, layout.n))
    np.subtract(a[:, 1] * q[:, 2], a[:, 2] * q[:, 1], out=D[:, 0])
    np.subtract(a[:, 2] * q[:, 0], a[:, 0] * q[:, 2], out=D[:, 1])
    np.subtract(a[:, 0] * q[:, 1], a[:, 1] * q[:, 0], out=D[:, 2])
    if rot.all():
        Ar = a
    else:
        Ar = a * rot
        D[:, :, ~rot] = -a[:, :, ~rot]
    return ChannelKinematics(layout, R, p, a.transpose(0, 2, 1), q.transpose(0, 2, 1), Ar, D)


def take(kin: ChannelKinematics, index: np.ndarray) -> ChannelKinematics:
    """The same kinematics on a subset of its frames (`index` into B)."""
    return ChannelKinematics(
        kin.layout,
        kin.R[index],
        kin.p[index],
        kin.axis[index],
        kin.pivot[index],
        kin._Ar[index],
        kin._D[index],
    )
