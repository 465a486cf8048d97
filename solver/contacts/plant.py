"""The plant set: the constraint set that pins every detected contact (foot-contacts.md).

One constraint per foot point, priority 1, recruiting up to the root, constraining the point,
free between contacts (`hold_when_inactive` false: preservation keeps the original swing). Each
contact [s, e] is one world-frame position goal at the point's mean position over the contact,
its height set to the floor plus the point's median height over all its contacts, timed
``[s - r_in, s, e, e + r_out]``: each ramp is min(RAMP_S, half the gap to the point's
neighbouring contact on that side, the time to the clip's end on that side).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from solver.clip import Clip
from solver.contacts.detect import Contact, Detection, FootPoint
from solver.files.units import axis_index
from solver.kinematics import point_in_joint
from solver.sets.model import Constraint, ConstraintSet, Goal

RAMP_S = 0.1
PLANT_PRIORITY = 1
_US = 1e6  # timings are saved to the microsecond (solver.sets.io.TIMING_DECIMALS)


def _floor_us(t: float) -> float:
    return math.floor(t * _US + 1e-6) / _US


def _ceil_us(t: float) -> float:
    return math.ceil(t * _US - 1e-6) / _US


@dataclass(frozen=True)
class PlantedContact:
    """One contact as planted: its point, frames, the goal's `target` (clip units) and
    `timing` [t0, t1, t2, t3]."""

    point: int
    first: int
    last: int
    target: tuple[float, float, float]
    timing: tuple[float, float, float, float]


def _leg_overlaps(detection: Detection, c: Contact) -> tuple[Contact | None, bool]:
    """(the contact of the other point of `c`'s leg that is under way when `c` starts, or None;
    whether such a contact is under way when `c` ends)."""
    leg = detection.points[c.point].leg
    if leg is None:
        return None, False
    others = [
        o for o in detection.contacts if o.point != c.point and detection.points[o.point].leg == leg
    ]
    # Equal starts: the earlier point in the list (the heel) is planted first.
    under_way = [o for o in others if (o.first, o.point) < (c.first, c.point) <= (o.last, c.point)]
    at_end = any(
        o.first <= c.last < o.last or (o.first < c.last == o.last and o.point < c.point)
        for o in others
    )
    return (under_way[0] if under_way else None), at_end


def planted_contacts(detection: Detection) -> list[PlantedContact]:
    """Target and timing of every contact of `detection`, by point then time.

    The two points of a leg are one rigid foot: where a point's contact starts while the other
    point of its leg is planted, its target is its landing position relative to the planted
    point (the original foot's shape, so the two goals agree) and it steps in without a ramp;
    where it ends while the other point stays planted, it steps out without a ramp (the foot
    then pivots on the point that stays, from the pose both goals held)."""
    axis, sign = axis_index(detection.up)
    floor_height = sign * detection.floor
    duration = max(detection.n_frames - 1, 0) * detection.frame_time
    positions = detection.positions
    median_height = {}
    for p in range(len(detection.points)):
        contacts = detection.of_point(p)
        if contacts:
            frames = np.concatenate([np.arange(c.first, c.last + 1) for c in contacts])
            median_height[p] = float(np.median(detection.heights[frames, p]))
    targets: dict[Contact, np.ndarray] = {}
    steps: dict[Contact, tuple[bool, bool]] = {}
    first: dict[Contact, int] = {}
    for c in sorted(detection.contacts, key=lambda c: (c.first, c.point)):
        p = c.point
        planted, ends_planted = _leg_overlaps(detection, c)
        if planted is not None:
            q = planted.point
            target = targets[planted] + positions[c.first, p] - positions[c.first, q]
        else:
            target = positions[c.first : c.last + 1, p].mean(axis=0)
            target[axis] = sign * (floor_height + median_height[p])
        targets[c] = target
        first[c] = c.first
        steps[c] = (planted is not None, ends_planted)
    out = []
    for p in range(len(detection.points)):
        contacts = detection.of_point(p)
        for i, c in enumerate(contacts):
            step_in, step_out = steps[c]
            before = c.start if i == 0 else 0.5 * (c.start - contacts[i - 1].end)
            after = (
                duration - c.end
                if i == len(contacts) - 1
                else 0.5 * (contacts[i + 1].start - c.end)
            )
            start = first[c] * detection.frame_time
            t1, t2 = _floor_us(start), _ceil_us(c.end)
            t0 = t1 if step_in else max(0.0, _floor_us(t1 - min(RAMP_S, before)))
            t3 = t2 if step_out else _ceil_us(t2 + min(RAMP_S, after))
            if i + 1 < len(contacts):  # never past the half-way point to the next contact
                t3 = min(t3, _floor_us(0.5 * (c.end + contacts[i + 1].start)))
            t3 = max(t3, t2)
            target = targets[c]
            out.append(
                PlantedContact(
                    p, first[c], c.last, tuple(float(x) for x in target), (t0, t1, t2, t3)
                )
            )
    return out


def plant_set(detection: Detection, priority: int = PLANT_PRIORITY) -> ConstraintSet:
    """The version-1 constraint set (in clip units) that plants `detection`'s contacts.

    A point without contacts gets no constraint: one with no goals would hold its original
    trajectory on every frame (constraint-set-v1.md), fighting the other points' goals."""
    planted = planted_contacts(detection)
    constraints = []
    for p, point in enumerate(detection.points):
        goals = point_goals(planted, p)
        if not goals:  # a constraint without goals would hold the point on every frame
            continue
        constraints.append(plant_constraint(point, goals, priority))
    return ConstraintSet(constraints=tuple(constraints), units="clip")


def point_goals(planted: Sequence[PlantedContact], point: int) -> tuple[Goal, ...]:
    """The world-frame position goals of foot point `point`'s contacts in `planted`."""
    return tuple(
        Goal(kind="position", value=pc.target, timing=pc.timing, frame="world")
        for pc in planted
        if pc.point == point
    )


def plant_constraint(
    point: FootPoint, goals: tuple[Goal, ...], priority: int, name: str | None = None
) -> Constraint:
    """The plant constraint of a foot point with `goals`: recruiting up to the root,
    constraining the point, free between contacts; named after the point unless `name`."""
    return Constraint(
        name=point.name if name is None else name,
        effector=point.joint_name,
        priority=priority,
        offset=point.offset,
        recruit="root",
        constrain="point",
        hold_when_inactive=False,
        goals=goals,
    )


def with_plant(cset: ConstraintSet, plant: ConstraintSet) -> ConstraintSet:
    """`plant`'s constraints at priority 1 followed by `cset`'s, whose priorities move down by
    one. A name of `cset` that a plant constraint already uses gets " (set)" appended."""
    taken = {c.name for c in plant.constraints}
    own = []
    for c in cset.constraints:
        name = c.name
        while name in taken:
            name = f"{name} (set)"
        taken.add(name)
        own.append(replace(c, name=name, priority=c.priority + 1))
    return replace(cset, constraints=(*plant.constraints, *own))


def plant_for_set(cset: ConstraintSet, plant: ConstraintSet, factor: float) -> ConstraintSet:
    """`plant` (clip units) expressed in `cset`'s units: lengths divided by `factor`, the set's
    unit to clip units factor (`solver.sets.binding.set_to_clip_factor`)."""
    if cset.units == "clip" or factor == 1.0:
        return replace(plant, units=cset.units)

    def scaled(v: Sequence[float]) -> tuple[float, float, float]:
        return tuple(float(x) / factor for x in v)  # type: ignore[return-value]

    return replace(
        plant,
        units=cset.units,
        constraints=tuple(
            replace(
                c,
                offset=scaled(c.offset),
                goals=tuple(replace(g, value=scaled(g.value)) for g in c.goals),
            )
            for c in plant.constraints
        ),
    )


@dataclass(frozen=True)
class Drift:
    """Per foot point: the largest distance from the planted position over each contact's
    plateau, in the original and the edited clip (clip units), and the figure's size."""

    point: str
    joint: str
    contacts: int
    before: list[float]
    after: list[float]

    @property
    def max_before(self) -> float:
        return max(self.before, default=0.0)

    @property
    def max_after(self) -> float:
        return max(self.after, default=0.0)


def plateau_frames(clip: Clip, timing: Sequence[float]) -> np.ndarray:
    """Indices of the frames of `clip` on a goal's plateau [t1, t2]."""
    t = clip.times
    return np.flatnonzero((t >= timing[1] - 1e-9) & (t <= timing[2] + 1e-9))


def drift(detection: Detection, original: Clip, edited: Clip) -> list[Drift]:
    """How far each planted point is from its planted position over each contact's plateau,
    before (`original`) and after (`edited`) the edit."""
    from solver.kinematics import forward_kinematics

    poses = [forward_kinematics(c.skeleton, c.channels) for c in (original, edited)]
    planted = planted_contacts(detection)
    out = []
    for p, point in enumerate(detection.points):
        tracks = [point_in_joint(pose, point.joint, np.asarray(point.offset)) for pose in poses]
        before, after = [], []
        for pc in planted:
            if pc.point != p:
                continue
            frames = plateau_frames(original, pc.timing)
            target = np.asarray(pc.target)
            for track, values in zip(tracks, (before, after), strict=True):
                d = np.linalg.norm(track[frames] - target, axis=1)
                values.append(float(d.max(initial=0.0)))
        out.append(Drift(point.name, point.joint_name, len(before), before, after))
    return out


def drift_report(detection: Detection, original: Clip, edited: Clip) -> dict:
    """The report's `"foot_drift"` object: per point, its contacts' drift before and after."""
    return {
        "unit": "clip",
        "figure_size": float(detection.size),
        "points": [
            {
                "point": d.point,
                "joint": d.joint,
                "contacts": d.contacts,
                "max_before": d.max_before,
                "max_after": d.max_after,
                "before": d.before,
                "after": d.after,
            }
            for d in drift(detection, original, edited)
        ],
    }
