"""The constraint-set data model (../shared/specs/constraint-set-v1.md, and v2's orientation, aim
and centre-of-mass constraints: constraint-set-v2.md).

Two layers:
- `ConstraintSet` / `Constraint` / `Goal`: the file's content, by name and in the set's units,
  exactly what load/save round-trip (unknown optional fields kept in `extra`).
- `BoundSet` / `BoundConstraint` / `BoundGoal`: the same set bound to one clip: joint names
  resolved to indices (own or H-Anim names), lengths converted to the clip's units, constrained
  directions as world-frame rows, joint limits per channel column. The solver sees only this.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Timing = tuple[float, float, float, float]
Recruit = Literal["root"] | int | tuple[str, ...]

# The effector names of the whole body's centre of mass (v2), both spellings kept as written.
CENTRE_OF_MASS = ("centre_of_mass", "center_of_mass")


@dataclass(frozen=True)
class Goal:
    """One goal. `value` is the target (position goal), the offset (offset goal), or the
    rotation [x, y, z, w] as written in the file (v2 "orientation" and "turn" goals; it is
    normalised when bound to a clip)."""

    kind: Literal["position", "offset", "orientation", "turn"]
    value: Vec3 | Quat
    timing: Timing
    frame: str = "world"
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Constraint:
    """One constraint. `constrain` is "point", "plane" or "line" (v1), "orientation" or "aim"
    (v2); `direction` the plane normal or line direction (world frame), or the aim axis (the
    effector's local frame), as written in the file; None for a point or an orientation.
    `effector` "centre_of_mass" or "center_of_mass" (v2, spelling kept) is the whole body's
    centre of mass (`is_centre_of_mass`)."""

    name: str
    effector: str
    priority: int
    offset: Vec3 = (0.0, 0.0, 0.0)
    recruit: Recruit = "root"
    constrain: Literal["point", "plane", "line", "orientation", "aim"] = "point"
    direction: Vec3 | None = None
    hold_when_inactive: bool = True
    goals: tuple[Goal, ...] = ()
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def is_centre_of_mass(self) -> bool:
        return self.effector in CENTRE_OF_MASS


@dataclass(frozen=True)
class ConstraintSet:
    """A whole constraint set. `joint_limits[joint][channel] = (min_deg, max_deg)`.

    `source` is the file it was loaded from (used to name the file in errors raised later, e.g.
    when binding to a clip); it is not part of the content and not compared.

    `masses` (v2) the optional override of the centre of mass's segment masses, joint name ->
    positive number (only ratios matter); None when the file has no `masses` field.
    """

    constraints: tuple[Constraint, ...] = ()
    units: Literal["clip", "m", "cm", "mm", "in"] = "clip"
    preserve_joint_angles: bool = True
    joint_limits: Mapping[str, Mapping[str, tuple[float, float]]] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)
    source: str | None = field(default=None, compare=False)
    masses: Mapping[str, float] | None = None


@dataclass(frozen=True, eq=False)
class BoundGoal:
    """A goal bound to a clip, `frame` a joint index or -1 (world). `value`: (3,) clip units for
    "position" and "offset" goals; (4,) a unit quaternion [x, y, z, w] (scalar last) expressed in
    the goal's frame for "orientation" and "turn" goals (v2)."""

    kind: Literal["position", "offset", "orientation", "turn"]
    value: np.ndarray
    timing: Timing
    frame: int = -1


@dataclass(frozen=True, eq=False)
class BoundConstraint:
    """A constraint bound to a clip.

    `effector` joint index; `offset` (3,) clip units in the effector's frame; `recruit_joints`
    the joints whose channels this constraint may use (rotation channels, plus the root's
    position channels when the root is recruited); `rows` (m, 3) orthonormal world-frame
    directions of the constrained dimensions (point: identity, m=3; plane: the unit normal, m=1;
    line: two unit vectors orthogonal to the direction, m=2).

    `task` (v2) says what the rows constrain:
    - "point": the effector point (effector joint + offset), rows as above;
    - "orientation": the effector joint's world orientation, `rows` the identity (m=3);
    - "aim": the direction of the effector's local axis `aim_axis` (3,) (unit), taken from the
      effector point, pointing at the goals' positions; `rows` (2, 3) zeros (m=2: the rows are
      built per frame by the solver);
    - "com": the centre of mass: the mass-weighted mean of `com_points` (S, 3), each fixed in
      joint `com_joints[s]`'s frame (clip units), with weights `com_weights` (S,) summing to 1;
      rows as for a point (point, line or plane); `effector` is the root joint and `offset`
      zero (neither is used).
    """

    name: str
    priority: int
    effector: int
    offset: np.ndarray
    recruit_joints: tuple[int, ...]
    rows: np.ndarray
    hold_when_inactive: bool
    goals: tuple[BoundGoal, ...]
    task: Literal["point", "orientation", "aim", "com"] = "point"
    aim_axis: np.ndarray | None = None
    com_joints: tuple[int, ...] = ()
    com_points: np.ndarray | None = None
    com_weights: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class BoundSet:
    """A constraint set bound to one clip.

    `limits` maps a channel column of the clip to (min_deg, max_deg); `set_to_clip` is the factor
    from the set's length unit to the clip's (errors are reported back in set units by dividing).
    """

    constraints: tuple[BoundConstraint, ...]
    preserve_joint_angles: bool
    limits: Mapping[int, tuple[float, float]]
    set_to_clip: float
