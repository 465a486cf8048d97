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
        # -skew(x) @ Ar = Ar x x, column by column, without forming skew(x).
        x, a = x_world[:, :, None], self._Ar
        J = np.empty(a.shape)
        J[:, 0] = x[:, 2] * a[:, 1] - x[:, 1] * a[:, 2]
        J[:, 1] = x[:, 0] * a[:, 2] - x[:, 2] * a[:, 0]
        J[:, 2] = x[:, 1] * a[:, 0] - x[:, 0] * a[:, 1]
        J -= self._D
        J *= self.layout.moves[joint]
        return J


def evaluate(layout: DofLayout, values: np.ndarray) -> ChannelKinematics:
    """Batched FK for solver values (B, C + 1) (see `solver_channels`)."""
    B = values.shape[0]
    ang = values[:, layout._slot_cols].transpose(2, 0, 1)  # (3 slots, B, M)
    M = layout.fk_joints.size
    # Elementary rotations about each slot's axis i: 1 at (i, i), cos at (j, j) and (k, k),
    # -sin at (j, k), sin at (k, j) with j, k the next axes (padding slots: the identity).
    s, c = np.sin(ang), np.cos(ang)
    E = np.zeros((3, B, M, 9))
    ii, jj, kk, jk, kj = layout._slot_entries  # each (3, M) flat indices into the 3x3
    sl, jt = np.arange(3)[:, None], np.arange(M)[None, :]
    E[sl, :, jt, ii] = 1.0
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
    ax_local[..., 0] = eye[layout._slot_axis[:, 0]]
    jt1 = np.arange(M)
    ax_local[..., 1] = Q1[:, jt1, :, layout._slot_axis[:, 1]].transpose(1, 0, 2)
    ax_local[..., 2] = Q2[:, jt1, :, layout._slot_axis[:, 2]].transpose(1, 0, 2)
    sk = layout.skeleton
    t_local = np.broadcast_to(sk.offsets[layout.fk_joints], (B, M, 3)).copy()
    if layout._has_pos.any():
        t_local = np.where(layout._has_pos, values[:, layout._pos_cols], t_local)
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
    n = layout.n
    axis = np.empty((B, n, 3))
    rot = layout.dof_rotation
    rows_r, slots_r = layout._dof_row[rot], layout._dof_slot[rot]
    axis[:, rot] = ax_world[:, rows_r, :, slots_r].transpose(1, 0, 2)
    rows_p, slots_p = layout._dof_row[~rot], layout._dof_slot[~rot]
    axis[:, ~rot] = R_par[:, rows_p, :, slots_p].transpose(1, 0, 2)
    pivot = p[:, layout._dof_row]
    # Jacobian pieces: rotation unknown i: axis_i x (x - pivot_i) = -skew(x) axis_i - axis_i x
    # pivot_i; position unknown: axis_i.
    a = axis.transpose(0, 2, 1)  # (B, 3, n)
    q = pivot.transpose(0, 2, 1)
    cross_ap = np.stack(
        [
            a[:, 1] * q[:, 2] - a[:, 2] * q[:, 1],
            a[:, 2] * q[:, 0] - a[:, 0] * q[:, 2],
            a[:, 0] * q[:, 1] - a[:, 1] * q[:, 0],
        ],
        axis=1,
    )
    Ar = a * rot
    D = np.where(rot, cross_ap, -a)
    return ChannelKinematics(layout, R, p, axis, pivot, Ar, D)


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
