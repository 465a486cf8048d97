"""Immutable skeleton topology: joint names, parents in topological order, offsets, channels.

Joint index order is the BVH file order, which is topological (a parent precedes its children).
A skeleton may have several roots (parent -1). Channels are the BVH channel names of each joint,
in file order; the clip's channel array has one column per channel, joint after joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from solver.readonly import readonly

ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
CHANNEL_NAMES = POSITION_CHANNELS + ROTATION_CHANNELS


@dataclass(frozen=True)
class Joint:
    """One joint as the BVH file declares it.

    `offset` is the rest translation from the parent's frame (parent units); `channels` the BVH
    channel names in file order; `end_sites` the offsets of its End Site children, if any.
    """

    name: str
    parent: int
    offset: tuple[float, float, float]
    channels: tuple[str, ...] = ()
    end_sites: tuple[tuple[float, float, float], ...] = ()


@dataclass(frozen=True, eq=False)
class Skeleton:
    """Topology and rest offsets. Build with `Skeleton(joints)`; never mutated afterwards.

    Derived arrays (all read-only):
    - `parents` (J,) int, -1 for a root;
    - `offsets` (J, 3) rest translations in the parent frame;
    - `channel_start` (J + 1,) first column of each joint in the (F, C) channel array;
    - `channel_joint` (C,) joint of each column, `channel_is_rotation` (C,) bool,
      `channel_axis` (C,) 0/1/2 for X/Y/Z;
    - `rotation_order[j]` e.g. "ZXY", `rotation_columns[j]` its columns in that order;
    - `position_columns[j]` (3,) column of X/Y/Z position or -1 where the joint has none;
    - `rotation_slots`: each joint's rotation slots in its channel order, the column (J, 3), -1
      where the joint has fewer rotation channels, and the axis 0/1/2 (J, 3) (0 there).
    """

    joints: tuple[Joint, ...]
    names: tuple[str, ...] = field(init=False)
    parents: np.ndarray = field(init=False)
    offsets: np.ndarray = field(init=False)
    channel_start: np.ndarray = field(init=False)
    channel_joint: np.ndarray = field(init=False)
    channel_is_rotation: np.ndarray = field(init=False)
    channel_axis: np.ndarray = field(init=False)
    rotation_order: tuple[str, ...] = field(init=False)
    rotation_columns: tuple[tuple[int, ...], ...] = field(init=False)
    position_columns: np.ndarray = field(init=False)
    rotation_slots: tuple[np.ndarray, np.ndarray] = field(init=False)

    def __init__(self, joints: Sequence[Joint]):
        joints = tuple(joints)
        if not joints:
            raise ValueError("a skeleton needs at least one joint")
        names = tuple(j.name for j in joints)
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"duplicate joint names: {dup}")
        parents = np.array([j.parent for j in joints], dtype=np.int64)
        for i, p in enumerate(parents):
            if not -1 <= p < i:
                raise ValueError(f"joint {names[i]!r}: parent {p} is not an earlier joint")
        starts = [0]
        ch_joint, ch_rot, ch_axis = [], [], []
        orders, rot_cols, slot_cols, slot_axes = [], [], [], []
        pos_cols = np.full((len(joints), 3), -1, dtype=np.int64)
        for i, j in enumerate(joints):
            order, cols = "", []
            for n, ch in enumerate(j.channels):
                if ch not in CHANNEL_NAMES:
                    raise ValueError(f"joint {j.name!r}: unknown channel {ch!r}")
                col = starts[-1] + n
                axis = "XYZ".index(ch[0])
                ch_joint.append(i)
                ch_axis.append(axis)
                is_rot = ch.endswith("rotation")
                ch_rot.append(is_rot)
                if is_rot:
                    if ch[0] in order:
                        raise ValueError(f"joint {j.name!r}: channel {ch!r} listed twice")
                    order += ch[0]
                    cols.append(col)
                else:
                    if pos_cols[i, axis] >= 0:
                        raise ValueError(f"joint {j.name!r}: channel {ch!r} listed twice")
                    pos_cols[i, axis] = col
            starts.append(starts[-1] + len(j.channels))
            orders.append(order)
            rot_cols.append(tuple(cols))
            slot_cols.append([*cols, -1, -1, -1][:3])
            slot_axes.append([*("XYZ".index(a) for a in order), 0, 0, 0][:3])
        set_ = object.__setattr__
        set_(self, "joints", joints)
        set_(self, "names", names)
        set_(self, "parents", readonly(parents))
        set_(self, "offsets", readonly(np.array([j.offset for j in joints], dtype=float)))
        set_(self, "channel_start", readonly(np.array(starts, dtype=np.int64)))
        set_(self, "channel_joint", readonly(np.array(ch_joint, dtype=np.int64)))
        set_(self, "channel_is_rotation", readonly(np.array(ch_rot, dtype=bool)))
        set_(self, "channel_axis", readonly(np.array(ch_axis, dtype=np.int64)))
        set_(self, "rotation_order", tuple(orders))
        set_(self, "rotation_columns", tuple(rot_cols))
        set_(self, "position_columns", readonly(pos_cols))
        slots = np.array(slot_cols, dtype=np.int64), np.array(slot_axes, dtype=np.int64)
        set_(self, "rotation_slots", (readonly(slots[0]), readonly(slots[1])))

    # ----------------------------------------------------------------- sizes and lookups
    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_channels(self) -> int:
        return int(self.channel_start[-1])

    @property
    def roots(self) -> tuple[int, ...]:
        return tuple(int(i) for i in np.flatnonzero(self.parents < 0))

    def index(self, name: str) -> int:
        """Index of the joint called `name` (its own name, exactly); KeyError if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(name) from None

    def channel_names(self, joint: int) -> tuple[str, ...]:
        return self.joints[joint].channels

    def columns(self, joint: int) -> range:
        """Columns of the (F, C) channel array that belong to `joint`."""
        return range(int(self.channel_start[joint]), int(self.channel_start[joint + 1]))

    def children(self, joint: int) -> tuple[int, ...]:
        return tuple(int(i) for i in np.flatnonzero(self.parents == joint))

    def ancestors(self, joint: int) -> tuple[int, ...]:
        """Ancestors of `joint`, nearest first, ending at its root (the joint itself excluded)."""
        out = []
        p = int(self.parents[joint])
        while p >= 0:
            out.append(p)
            p = int(self.parents[p])
        return tuple(out)

    def chain(self, joint: int) -> tuple[int, ...]:
        """`joint` and its ancestors, nearest first (the joints whose channels move it)."""
        return (joint, *self.ancestors(joint))

    def is_ancestor(self, ancestor: int, joint: int) -> bool:
        return ancestor in self.ancestors(joint)

    def descendants(self, joint: int) -> tuple[int, ...]:
        """Every joint below `joint` (excluded), in topological order."""
        inside = np.zeros(self.n_joints, dtype=bool)
        inside[joint] = True
        for i in range(joint + 1, self.n_joints):
            p = self.parents[i]
            if p >= 0 and inside[p]:
                inside[i] = True
        inside[joint] = False
        return tuple(int(i) for i in np.flatnonzero(inside))

    def depth(self, joint: int) -> int:
        return len(self.ancestors(joint))

    @property
    def bones(self) -> np.ndarray:
        """(B, 2) int pairs (parent, child) for every non-root joint: the lines to draw."""
        child = np.flatnonzero(self.parents >= 0)
        return np.stack([self.parents[child], child], axis=1)
