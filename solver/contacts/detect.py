"""Foot contacts of a clip: the foot points, the floor, the frames each point stands on it.

The contract is ../shared/specs/foot-contacts.md; the method and its defaults are explained in
docs/contacts.md. Pure numpy: never imports Qt.

Foot points, per leg: the heel (the ankle joint, H-Anim ``l_talocrural`` / ``r_talocrural``)
and the toe (the toe joint below the ankle, H-Anim ``l_metatarsophalangeal_2``; else the ankle's
End Site; else the ankle's only child joint). `feet` names other joints (own or H-Anim names);
a named joint whose child is the only other named joint below it makes one rigid foot with it,
heel and toe, as the H-Anim points do.

A point is in contact on frame i when its height above the floor is at most `height` and its
speed (central difference, all three axes) is at most `speed`. The floor is the plane across
the clip's up axis at a low percentile (FLOOR_PERCENTILE) of every foot point's height over the
clip. Gaps shorter than `min_gap` between two runs of contact frames are closed first, then runs
shorter than `min_contact` are dropped (lengths count frames × frame time).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from solver.clip import Clip
from solver.errors import InputError
from solver.files.units import axis_index, clip_units
from solver.kinematics import forward_kinematics, point_in_joint
from solver.names.hanim import UnknownJointNameError, hanim_names, joints_listed, resolve_joint
from solver.skeleton import Skeleton

# Defaults, relative to the figure's size (its height along up, `ClipUnits.height`).
HEIGHT_FRACTION = 0.03  # 5 cm on a 1.7 m figure
SPEED_FRACTION = 0.5  # 0.85 m/s on a 1.7 m figure
MIN_CONTACT_S = 0.1
MIN_GAP_S = 0.05
FLOOR_PERCENTILE = 2.0

_SIDES = (("l", "left"), ("r", "right"))
LOOKED_FOR = (
    "l_talocrural / r_talocrural (H-Anim 1.1 l_ankle / r_ankle), with l_metatarsophalangeal_2 / "
    "r_metatarsophalangeal_2 or the ankle's End Site as the toe"
)


class NoFootError(InputError):
    """No foot point could be found in the clip (by H-Anim names, or the names given)."""


@dataclass(frozen=True)
class FootPoint:
    """One foot point: `name` ("left heel", ...), the `joint` it is fixed in (index and own
    name `joint_name`) and its `offset` in that joint's frame (clip units)."""

    name: str
    joint: int
    joint_name: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # The foot it is one rigid piece of with another point: "left", "right"; for --feet points
    # the heel's name (`_rigid_feet`); None: planted alone.
    leg: str | None = None


@dataclass(frozen=True)
class Contact:
    """One contact of a foot point: frames `first`..`last` (inclusive), times `start`, `end`."""

    point: int  # index into Detection.points
    first: int
    last: int
    start: float
    end: float


@dataclass(frozen=True, eq=False)
class Detection:
    """What `detect_contacts` found.

    `floor` the floor's height along the (signed) `up` axis, clip units; `size` the figure's
    size (its height along up) the default thresholds are relative to; `height` and `speed` the
    thresholds used (clip units, per second); `positions` (F, P, 3) world trajectories of the
    points and `heights` (F, P) their heights above the floor; `in_contact` (F, P) the final
    contact frames; `contacts` every contact, by point then time.
    """

    points: tuple[FootPoint, ...]
    up: str
    floor: float
    size: float
    height: float
    speed: float
    min_contact: float
    min_gap: float
    frame_time: float
    positions: np.ndarray
    heights: np.ndarray
    in_contact: np.ndarray
    contacts: tuple[Contact, ...]

    @property
    def n_frames(self) -> int:
        return int(self.positions.shape[0])

    def of_point(self, p: int) -> list[Contact]:
        return [c for c in self.contacts if c.point == p]

    def share(self, p: int) -> float:
        """The fraction of frames point `p` is in contact."""
        return float(self.in_contact[:, p].mean()) if self.n_frames else 0.0

    def to_json(self, clip: Clip) -> dict:
        """The `defmove contacts --json` document (foot-contacts.md)."""
        return {
            "floor": float(self.floor),
            "up": self.up,
            "contacts": [
                {
                    "point": self.points[c.point].name,
                    "joint": self.points[c.point].joint_name,
                    "start": round(float(c.start), 6),
                    "end": round(float(c.end), 6),
                    "frames": [int(c.first), int(c.last)],
                }
                for c in self.contacts
            ],
        }


def _toe_of(skel: Skeleton, ankle: int, toe_hanim: str, mapped: Sequence[str | None]):
    """(joint, offset) of the toe point below `ankle`, or None."""
    below = set(skel.descendants(ankle))
    if toe_hanim in mapped and mapped.index(toe_hanim) in below:
        return mapped.index(toe_hanim), (0.0, 0.0, 0.0)
    sites = skel.joints[ankle].end_sites
    if sites:
        return ankle, tuple(float(x) for x in sites[0])
    children = skel.children(ankle)
    if len(children) == 1:
        return children[0], (0.0, 0.0, 0.0)
    return None


def foot_points(
    skel: Skeleton, feet: Sequence[str] | None = None, source: str | None = None
) -> tuple[FootPoint, ...]:
    """The foot points of `skel`: by H-Anim names, or the joints named in `feet` (own or H-Anim
    names). Raises `NoFootError` (naming `source` and what was looked for) when there is none;
    for a name in `feet` like none of the clip's, listing the clip's joints, as binding does
    for a set's unknown joint."""
    if feet:
        points = []
        for name in feet:
            try:
                j = resolve_joint(skel.names, name)
            except UnknownJointNameError as exc:
                message = f"--feet: {exc}"
                if not exc.suggestions:  # nothing alike: say what the names are
                    message += f"; {joints_listed(skel.names, source)}"
                raise NoFootError(message, source) from None
            points.append(FootPoint(name, j, skel.names[j]))
        if len({p.name for p in points}) != len(points):
            raise NoFootError(f"--feet names a joint twice: {', '.join(feet)}", source)
        return _rigid_feet(skel, points)
    mapped = hanim_names(skel.names)
    points = []
    for s, side in _SIDES:
        ankle_name = f"{s}_talocrural"
        if ankle_name not in mapped:
            continue
        ankle = mapped.index(ankle_name)
        points.append(FootPoint(f"{side} heel", ankle, skel.names[ankle], leg=side))
        toe = _toe_of(skel, ankle, f"{s}_metatarsophalangeal_2", mapped)
        if toe is not None:
            j, offset = toe
            points.append(FootPoint(f"{side} toe", j, skel.names[j], offset, side))  # type: ignore[arg-type]
    if not points:
        raise NoFootError(
            f"no foot point found among the clip's {skel.n_joints} joints: looked for the "
            f"H-Anim joints {LOOKED_FOR}; name the foot joints with --feet J,...",
            source,
        )
    return tuple(points)


def _rigid_feet(skel: Skeleton, points: Sequence[FootPoint]) -> tuple[FootPoint, ...]:
    """`--feet` points with the heel and toe of one foot paired (one `leg`, the heel's name):
    a point whose joint is the parent of exactly one other point's joint, itself the child of
    no other point's, is a heel and that other its toe. A heel and toe planted independently
    disagree about the foot's length where one lands or lifts while the other is planted
    (docs/contacts.md, "The two points of a leg are one rigid foot"); every other point is
    planted on its own."""
    by_joint = {p.joint: k for k, p in enumerate(points)}
    legs: list[str | None] = [None] * len(points)
    for k, p in enumerate(points):
        toes = [by_joint[c] for c in skel.children(p.joint) if c in by_joint]
        parent = int(skel.parents[p.joint])
        if len(toes) == 1 and parent not in by_joint and legs[toes[0]] is None:
            kids = [c for c in skel.children(points[toes[0]].joint) if c in by_joint]
            if not kids:
                legs[k] = legs[toes[0]] = p.name
    return tuple(replace(p, leg=leg) for p, leg in zip(points, legs, strict=True))


def point_positions(clip: Clip, points: Sequence[FootPoint]) -> np.ndarray:
    """(F, P, 3) world trajectories of `points` over `clip`."""
    pose = forward_kinematics(clip.skeleton, clip.channels)
    out = np.empty((clip.n_frames, len(points), 3))
    for k, p in enumerate(points):
        out[:, k] = point_in_joint(pose, p.joint, np.asarray(p.offset))
    return out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) inclusive frame pairs of the runs of True in `mask` (1-D)."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def clean_runs(
    mask: np.ndarray, frame_time: float, min_contact: float, min_gap: float
) -> list[tuple[int, int]]:
    """The runs of `mask` with gaps shorter than `min_gap` closed, then runs shorter than
    `min_contact` dropped (a length is its frame count × `frame_time`)."""
    eps = 1e-9
    merged: list[tuple[int, int]] = []
    for a, b in runs(mask):
        if merged and (a - merged[-1][1] - 1) * frame_time < min_gap - eps:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return [(a, b) for a, b in merged if (b - a + 1) * frame_time >= min_contact - eps]


def _positive(value: float | None, what: str, source: str | None) -> None:
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise InputError(f"{what} must be a finite number >= 0, got {value!r}", source)


def detect_contacts(
    clip: Clip,
    *,
    feet: Sequence[str] | None = None,
    height: float | None = None,
    speed: float | None = None,
    min_contact: float = MIN_CONTACT_S,
    min_gap: float = MIN_GAP_S,
    clip_units_override: str | None = None,
    up: str | None = None,
) -> Detection:
    """The foot contacts of `clip` (see the module docstring).

    `height` (clip units) and `speed` (clip units per second) default to HEIGHT_FRACTION and
    SPEED_FRACTION of the figure's size; `up` overrides the detected up axis ("auto" or None:
    detect). Raises `NoFootError` when no foot point is found, `InputError` for a negative or
    non-finite threshold.
    """
    source = clip.source
    for value, what in ((height, "--height"), (speed, "--speed")):
        _positive(value, what, source)
    _positive(min_contact, "min_contact", source)
    _positive(min_gap, "min_gap", source)
    points = foot_points(clip.skeleton, feet, source)
    units = clip_units(
        clip,
        override_units=None if clip_units_override in (None, "auto") else clip_units_override,
        override_up=None if up in (None, "auto") else up,
    )
    size = float(units.height) if units.height > 0 else 1.0
    axis, sign = axis_index(units.up)
    F, P = clip.n_frames, len(points)
    positions = point_positions(clip, points) if F else np.zeros((0, P, 3))
    raw = sign * positions[:, :, axis]
    floor = float(np.percentile(raw, FLOOR_PERCENTILE)) if F else 0.0
    heights = raw - floor
    # Each point's own lowest level (the ankle stands a few cm above the floor when the foot is
    # flat): the height threshold is measured from there, so a heel on the floor counts.
    rest = np.percentile(raw, FLOOR_PERCENTILE, axis=0) if F else np.zeros(P)
    clearance = raw - rest
    h_max = HEIGHT_FRACTION * size if height is None else float(height)
    v_max = SPEED_FRACTION * size if speed is None else float(speed)
    if F >= 2:
        velocity = np.gradient(positions, clip.frame_time, axis=0)
        speeds = np.linalg.norm(velocity, axis=2)
    else:
        speeds = np.zeros((F, P))
    candidate = (clearance <= h_max) & (speeds <= v_max)
    in_contact = np.zeros((F, P), dtype=bool)
    contacts = []
    dt = clip.frame_time
    for k in range(P):
        for a, b in clean_runs(candidate[:, k], dt, min_contact, min_gap):
            in_contact[a : b + 1, k] = True
            contacts.append(Contact(k, a, b, a * dt, b * dt))
    for a in (positions, heights, in_contact):
        a.setflags(write=False)
    return Detection(
        points=points,
        up=units.up,
        floor=sign * floor,
        size=size,
        height=h_max,
        speed=v_max,
        min_contact=float(min_contact),
        min_gap=float(min_gap),
        frame_time=dt,
        positions=positions,
        heights=heights,
        in_contact=in_contact,
        contacts=tuple(contacts),
    )
