"""Bind a constraint set to a clip: names to indices, lengths to clip units, directions to rows.

Joint names (effector, goal frame, recruit list, joint_limits keys) are the clip's own names or
H-Anim names, resolved by `solver.names.hanim.resolve_joint`; an unknown one is refused at its JSON
path with the closest valid names (none alike: the clip's first joints, and `defmove info CLIP`).
Lengths (offsets, targets, goal offsets) are multiplied by
`set_to_clip = UNIT_METRES[set units] / UNIT_METRES[clip units]` (1 for a set in "clip" units).

Lengths are bounded relative to the clip: every component of an offset, a target or a goal
offset, converted to clip units, lies within `limits.MAX_FIGURE_REACHES` (1,000) times the clip's
reach (`solver.files.units.figure_reach`: the figure size plus the largest root offset and
position channel value); a target a million figure sizes away is refused, not solved.

Warnings, logged once per clip (the command line prints them on stderr, the exit status
unchanged) and only once the whole set has bound (`bind_constraint_set` holds every warning
given on the way, the units detection's too): a world-frame target far outside the space
the clip's figure moves in (`far_world_targets`: a set in "clip" units made on a clip of other
units, or for another up axis, which a set does not record), and a goal in its effector's own
frame that can never be met (`unmeetable_own_frame_goals`).

Recruiting (`BoundConstraint.recruit_joints`, ascending joint indices):
- ``"root"``: every ancestor of the effector up to its root, the root included (its translation
  takes part in solving) also when the effector is the root itself;
- an integer N: the N nearest ancestors; N beyond the root is clamped to the whole chain (the
  same set then applies to shallower skeletons);
- a list: exactly those joints.
For "root" and N the effector joint itself is added when its own channels move the effector
point: when the offset is non-zero (its rotation swings the point) or when it is a root with
position channels (its translation carries the point). A joint's own rotation does not move its
origin, so a zero-offset effector is otherwise left out.

Version 2 (constraint-set-v2.md; `BoundConstraint.task`):
- "orientation": rows the identity (3, 3), offset zero (the file's offset is ignored), goals
  "orientation" / "turn" with `value` the normalised quaternion [x, y, z, w] (4,); for "root"
  and N the effector joint is always recruited (its own rotation turns its frame).
- "aim": `aim_axis` the normalised axis (effector's local frame), rows zeros (2, 3) (the solver
  builds them per frame), offset the effector point as for a point; position goals only; the
  effector joint is always recruited for "root" and N (its rotation turns the axis).
- "com": `effector` the (first) root joint, offset zero, rows as for a point, line or plane;
  recruit "root" = every joint with rotation channels plus the roots (their translation), a list
  = those joints; `com_joints` / `com_points` (S, 3) / `com_weights` (S,) from
  `solver.names.masses`: the set's `masses` override (names resolved like every joint name),
  else the de Leva (1996) table through H-Anim names, else bone lengths, which is logged as a
  warning once per clip (the command line prints it on stderr), only once the whole set has
  bound: a clip the set is refused on gets the refusal alone.
"""

from __future__ import annotations

import functools
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from solver import limits
from solver.clip import Clip, warn_once, warnings_if_done
from solver.errors import ConstraintSetError
from solver.files.units import (
    UNIT_METRES,
    ClipUnits,
    figure_reach,
    motion_points,
    skeleton_size,
)
from solver.files.units import clip_units as detect_clip_units
from solver.names.hanim import (
    canonical_hanim,
    hanim_names,
    joints_listed,
    normalize_name,
    resolve_joint,
)
from solver.names.masses import Segments, default_segments, override_segments
from solver.readonly import readonly
from solver.sets.io import check_constraint_set, json_path
from solver.sets.model import (
    BoundConstraint,
    BoundGoal,
    BoundSet,
    Constraint,
    ConstraintSet,
)
from solver.skeleton import Skeleton

Parts = Sequence[str | int]

log = logging.getLogger(__name__)


def _resolve(
    skel: Skeleton, name: str, path: str | None, parts: Parts, clip_source: str | None = None
) -> int:
    try:
        return int(resolve_joint(skel.names, name))
    except KeyError as exc:  # hanim's UnknownJointNameError is a KeyError
        suggestions = getattr(exc, "suggestions", ())
        message = f"unknown joint {name!r}: the clip has no joint of that name (own or H-Anim)"
        if not suggestions:  # nothing alike: say what the names are and where to see them
            message += f"; {joints_listed(skel.names, clip_source)}"
        raise ConstraintSetError(message, path, json_path(parts), suggestions) from None


class _Resolver:
    """`resolve_joint` for many names of one skeleton: the same rules, in the same order (own
    name, H-Anim name, the one own name equal up to prefixes, case and separators), through
    dictionaries built once, so a set naming many joints binds in linear time. An unknown name
    goes to `resolve_joint` itself for its error and suggestions."""

    def __init__(self, skel: Skeleton, clip_source: str | None = None):
        self.skel = skel
        self.clip_source = clip_source  # names the clip in the hint of an unknown name
        self.own = {name: i for i, name in reversed(list(enumerate(skel.names)))}
        self._hanim: dict[str, int] | None = None
        self._loose: dict[str, list[int]] = {}

    def __call__(self, name: str, path: str | None, parts: Parts) -> int:
        i = self.own.get(name)
        if i is not None:
            return i
        if self._hanim is None:
            self._hanim = {}
            for j, h in enumerate(hanim_names(self.skel.names)):
                if h is not None:
                    self._hanim.setdefault(h, j)
            for j, own in enumerate(self.skel.names):
                self._loose.setdefault(normalize_name(own), []).append(j)
        hanim = canonical_hanim(name)
        if hanim is not None and hanim in self._hanim:
            return self._hanim[hanim]
        key = normalize_name(name)
        loose = self._loose.get(key, ())
        if key and len(loose) == 1:
            return loose[0]
        return _resolve(self.skel, name, path, parts, self.clip_source)


def _check_length(
    values: Sequence[float], factor: float, bound: float, units: str, path: str | None, parts: Parts
) -> None:
    """Every component of a length, converted to clip units, within ±bound."""
    for k, x in enumerate(values):
        if not abs(x * factor) <= bound:
            raise ConstraintSetError(
                f"{x:g} is out of range for this clip: lengths lie within "
                f"{limits.MAX_FIGURE_REACHES:g} times the clip's reach, ±{bound / factor:.6g} "
                f"{'clip units' if units == 'clip' else units}",
                path,
                json_path([*parts, k]),
            )


def set_to_clip_factor(
    cset: ConstraintSet, clip: Clip, clip_units: str | None = None, clip_up: str | None = None
) -> float:
    """Factor from the set's length unit to the clip's (1.0 for a set in "clip" units).

    `clip_units` overrides the detected clip unit, `clip_up` the up axis its height is measured
    along ("auto" or None: detect).
    """
    return _set_to_clip(
        cset, lambda: detect_clip_units(clip, override_units=clip_units, override_up=clip_up)
    )


def _set_to_clip(cset: ConstraintSet, units: Callable[[], ClipUnits]) -> float:
    """`set_to_clip_factor` with `units()` the clip's units, called only for a set not in
    "clip" units."""
    if cset.units == "clip":
        return 1.0
    return UNIT_METRES[cset.units] / UNIT_METRES[units().name]


def constraint_rows(constrain: str, direction: Sequence[float] | None) -> np.ndarray:
    """World-frame rows (m, 3) of the constrained dimensions, orthonormal.

    point: identity (3, 3); plane: the unit normal (1, 3); line: two unit vectors orthogonal to
    the unit direction and to each other (2, 3).
    """
    if constrain == "point":
        return np.eye(3)
    d = np.asarray(direction, dtype=float)
    d = d / np.abs(d).max()  # scale first: no overflow or underflow in the norm
    d = d / np.linalg.norm(d)
    if constrain == "plane":
        return d[None, :]
    # Cross with the axis least aligned with d for a well-conditioned orthogonal vector.
    helper = np.eye(3)[int(np.argmin(np.abs(d)))]
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(d, u)])


def recruited_joints(
    skel: Skeleton,
    effector: int,
    offset: Sequence[float],
    recruit: str | int | Sequence[int],
    include_effector: bool = False,
) -> tuple[int, ...]:
    """Joints (ascending) whose channels a constraint on `effector` may use.

    `recruit` is "root", a number of nearest ancestors, or already-resolved joint indices.
    `include_effector`: the effector joint is recruited for "root" and N whatever its offset
    (orientation and aim constraints: its own rotation turns what they constrain).
    """
    if not isinstance(recruit, str | int):
        return tuple(sorted(set(recruit)))
    ancestors = skel.ancestors(effector)
    is_root = not ancestors
    moves_itself = (
        include_effector
        or any(x != 0 for x in offset)
        or (is_root and bool((skel.position_columns[effector] >= 0).any()))
    )
    if recruit == "root":
        chosen = set(ancestors) | {skel.chain(effector)[-1]}
    else:
        chosen = set(ancestors[:recruit])
    if moves_itself:
        chosen.add(effector)
    return tuple(sorted(chosen))


def _normalised(v: Sequence[float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    a = a / np.abs(a).max()  # scale first: no overflow or underflow in the norm
    return a / np.linalg.norm(a)


def com_recruit(skel: Skeleton) -> tuple[int, ...]:
    """What "root" recruits for the centre of mass: every joint with rotation channels and the
    roots (their translation), ascending."""
    chosen = {j for j in range(skel.n_joints) if skel.rotation_columns[j]} | set(skel.roots)
    return tuple(sorted(chosen))


def _bind_constraint(
    c: Constraint,
    i: int,
    resolve: _Resolver,
    factor: float,
    bound: float,
    units: str,
    path: str | None,
    segments=None,
) -> BoundConstraint:
    skel = resolve.skel
    base: list[str | int] = ["constraints", i]
    com = c.is_centre_of_mass
    effector = skel.roots[0] if com else resolve(c.effector, path, [*base, "effector"])
    task = "com" if com else {"orientation": "orientation", "aim": "aim"}.get(c.constrain, "point")
    if task in ("point", "aim"):
        _check_length(c.offset, factor, bound, units, path, [*base, "offset"])
    if isinstance(c.recruit, tuple):
        seen: dict[int, int] = {}
        for k, name in enumerate(c.recruit):
            j = resolve(name, path, [*base, "recruit", k])
            if j in seen:
                raise ConstraintSetError(
                    f"{name!r} is the same joint as {c.recruit[seen[j]]!r} "
                    f"({json_path([*base, 'recruit', seen[j]])})",
                    path,
                    json_path([*base, "recruit", k]),
                )
            seen[j] = k
        recruit: str | int | tuple[int, ...] = tuple(seen)
    else:
        recruit = c.recruit
    goals = []
    for k, g in enumerate(c.goals):
        frame = -1
        if g.frame != "world":
            frame = resolve(g.frame, path, [*base, "goals", k, "frame"])
        if g.kind in ("orientation", "turn"):
            value = readonly(_normalised(g.value))
        else:
            field = "target" if g.kind == "position" else "offset"
            _check_length(g.value, factor, bound, units, path, [*base, "goals", k, field])
            value = readonly(np.asarray(g.value, dtype=float) * factor)
        goals.append(BoundGoal(g.kind, value, tuple(float(t) for t in g.timing), frame))
    offset = np.zeros(3) if task in ("orientation", "com") else np.asarray(c.offset) * factor
    extra: dict = {}
    if task == "orientation":
        rows = np.eye(3)
    elif task == "aim":
        rows = np.zeros((2, 3))
        extra["aim_axis"] = readonly(_normalised(c.direction or ()))
    else:
        rows = constraint_rows(c.constrain, c.direction)
    if task == "com":
        recruit_joints = com_recruit(skel) if recruit == "root" else tuple(sorted(recruit))
        extra["com_joints"] = segments.joints
        extra["com_points"] = segments.points
        extra["com_weights"] = segments.weights
    else:
        recruit_joints = recruited_joints(
            skel, effector, c.offset, recruit, include_effector=task in ("orientation", "aim")
        )
    return BoundConstraint(
        name=c.name,
        priority=c.priority,
        effector=effector,
        offset=readonly(np.asarray(offset, dtype=float)),
        recruit_joints=recruit_joints,
        rows=readonly(rows),
        hold_when_inactive=c.hold_when_inactive,
        goals=tuple(goals),
        task=task,
        **extra,
    )


# A world target further than this many figure sizes beyond the space the clip's figure moves
# in is warned of: the demo sets' targets are within 0.62 of it on every shared clip in their
# units (centimetres), and 2 to 134 outside on the clips in inches, CMU units or metres.
FAR_TARGET_SIZES = 1.0


def far_world_targets(
    constraints: Sequence[BoundConstraint], clip: Clip
) -> list[tuple[int, int, float]]:
    """(constraint, goal, figure sizes) of the world-frame position goals whose target lies
    more than `FAR_TARGET_SIZES` times the figure's size (`skeleton_size`) beyond every point
    the figure reaches in the clip (`motion_points`), along the constrained rows only (a
    plane's normal, a line's two crossing directions): a set in "clip" units made on a clip of
    other units, or with positions for another up axis, which a set does not record. Points,
    lines, planes and the centre of mass; not aims (a point to look at may be far away), not
    goals in a joint's frame. Not told apart: a set for another up axis on a clip in the same
    units (the demo set lies 0.75 figure sizes out on a Z-up clip in cm, and up to 0.62 on the
    Y-up clips in cm it was made for: docs/cli.md)."""
    chosen = {  # constraint -> [(goal, target (3,))]
        i: [(k, g.value) for k, g in enumerate(c.goals) if g.kind == "position" and g.frame == -1]
        for i, c in enumerate(constraints)
        if c.task in ("point", "com")
    }
    chosen = {i: goals for i, goals in chosen.items() if goals}
    if not chosen or clip.n_frames == 0:
        return []
    points = motion_points(clip)
    size = skeleton_size(clip.skeleton)
    out = []
    for i, goals in chosen.items():
        rows = constraints[i].rows
        along = points @ rows.T  # (P, m): the figure's coordinates along the rows, once
        lo, hi = along.min(axis=0), along.max(axis=0)
        for k, target in goals:
            t = rows @ target
            beyond = max(float(np.max(lo - t)), float(np.max(t - hi)))
            if beyond > FAR_TARGET_SIZES * size:
                out.append((i, k, beyond / size))
    return out


# Below this angle (radians) a goal in its effector's own frame counts as met already.
_OWN_FRAME_ANGLE = 1e-6


def unmeetable_own_frame_goals(
    constraints: Sequence[BoundConstraint], size: float
) -> list[tuple[int, int]]:
    """(constraint, goal) indices of the goals whose frame is their constraint's own effector
    joint and that can therefore never be met: the goal moves with the effector, so its error
    stays what it is in the joint's frame whatever the solve does. That is a point goal away from
    the effector point (a position) or from zero (an offset), an orientation or turn other than
    none, an aim at a point off the aim axis. Not listed: a goal met already, an aim goal within
    1e-6 of the figure's `size` of the effector point (it has no direction: the frame's aim is
    unconstrained, constraint-set-v2.md), and lines and planes (turning the joint can meet
    them)."""
    out = []
    for i, c in enumerate(constraints):
        for k, g in enumerate(c.goals):
            if g.frame != c.effector or c.task == "com":
                continue
            if c.task == "point":
                if c.rows.shape[0] < 3:  # a line or a plane
                    continue
                away = g.value - c.offset if g.kind == "position" else g.value
                unmet = np.linalg.norm(away) > 1e-6 * size
            elif c.task == "orientation":  # a unit quaternion [x, y, z, w] in that frame
                unmet = 2.0 * math.atan2(np.linalg.norm(g.value[:3]), abs(g.value[3]))
                unmet = unmet > _OWN_FRAME_ANGLE
            else:  # aim: the direction from the effector point to the goal, fixed in the joint
                away = g.value - c.offset
                distance = np.linalg.norm(away)
                unmet = distance > 1e-6 * size and float(
                    np.dot(away / distance, c.aim_axis)
                ) < math.cos(_OWN_FRAME_ANGLE)
            if unmet:
                out.append((i, k))
    return out


def _bind_masses(
    cset: ConstraintSet, resolve: _Resolver, path: str | None
) -> dict[int, float] | None:
    """The `masses` override by joint index (names resolved, one entry per joint), or None."""
    if cset.masses is None:
        return None
    out: dict[int, float] = {}
    origin: dict[int, str] = {}
    for name, mass in cset.masses.items():
        j = resolve(name, path, ["masses", name])
        if j in out:
            raise ConstraintSetError(
                f"{name!r} is the same joint as {origin[j]!r} ({json_path(['masses', origin[j]])})",
                path,
                json_path(["masses", name]),
            )
        out[j] = float(mass)
        origin[j] = name
    return out


def _warn_once(clip: Clip, text: str) -> None:
    warn_once(clip, text, log)


def centre_of_mass_segments(clip: Clip, masses: Mapping[int, float] | None = None) -> Segments:
    """The mass points of `clip`'s skeleton: the `masses` override (joint index -> mass), else
    the default table (`solver.names.masses`), whose fallbacks are said in `Segments.warning`
    (the caller logs it once the whole set has bound)."""
    skel = clip.skeleton
    if masses is not None:
        return override_segments(skel, masses, clip.channels)
    return default_segments(skel, clip.channels)


def _bind_limits(cset: ConstraintSet, resolve: _Resolver, path: str | None) -> dict[int, tuple]:
    skel = resolve.skel
    columns: dict[int, tuple[float, float]] = {}
    origin: dict[int, list[str | int]] = {}
    for key, channels in cset.joint_limits.items():
        j = resolve(key, path, ["joint_limits", key])
        own = skel.joints[j].channels
        for channel, (lo, hi) in channels.items():
            parts: list[str | int] = ["joint_limits", key, channel]
            if channel not in own:
                rotations = [ch for ch in own if ch.endswith("rotation")]
                raise ConstraintSetError(
                    f"joint {skel.names[j]!r} has no {channel} channel "
                    f"(its rotation channels: {', '.join(rotations) or 'none'})",
                    path,
                    json_path(parts),
                )
            if not lo <= hi:
                raise ConstraintSetError(
                    f"min {lo:g} is greater than max {hi:g}", path, json_path(parts)
                )
            column = int(skel.channel_start[j]) + own.index(channel)
            if column in columns:
                raise ConstraintSetError(
                    f"limits {skel.names[j]}.{channel} again (also {json_path(origin[column])})",
                    path,
                    json_path(parts),
                )
            columns[column] = (float(lo), float(hi))
            origin[column] = parts
    return columns


def bind_constraint_set(
    cset: ConstraintSet,
    clip: Clip,
    clip_units: str | None = None,
    path: str | os.PathLike[str] | None = None,
    clip_up: str | None = None,
) -> BoundSet:
    """`cset` bound to `clip`: joint indices, clip units, world rows, limit columns.

    `clip_units` overrides the clip's detected length unit and `clip_up` its up axis (only
    consulted when the set is not in "clip" units); `path` names the set in errors (default: the
    file it was loaded from).
    Raises `ConstraintSetError` (unknown joint name with suggestions, a limited channel the
    joint lacks, a duplicated joint...) before anything is solved.

    Every warning on the way (`warn_once`: the clip's units or up axis guessed, a centre of mass
    weighed by bone length, a target far off the clip, a goal in its effector's own frame) is
    held until the whole set has bound, then logged in the order it came: a clip the set is
    refused on gets the refusal alone.
    """
    with warnings_if_done():
        return _bind(cset, clip, clip_units, path, clip_up)


def _bind(
    cset: ConstraintSet,
    clip: Clip,
    clip_units: str | None,
    path: str | os.PathLike[str] | None,
    clip_up: str | None,
) -> BoundSet:
    where = str(path) if path is not None else cset.source
    check_constraint_set(cset, where)
    skel = clip.skeleton
    # The clip's units and up axis, detected once and only when needed: for the factor of a set
    # not in "clip" units, for the words of a far target's warning.
    units = functools.cache(
        lambda: detect_clip_units(clip, override_units=clip_units, override_up=clip_up)
    )
    factor = _set_to_clip(cset, units)
    if not (math.isfinite(factor) and factor > 0):
        raise ConstraintSetError(f"unusable unit factor {factor!r}", where, "units")
    resolve = _Resolver(skel, clip.source)
    joint_limits = _bind_limits(cset, resolve, where)
    reach = figure_reach(clip)
    if not math.isfinite(reach):  # pragma: no cover - BVH values are bounded by the reader
        raise ConstraintSetError(f"the clip's reach {reach!r} is not finite", where)
    bound = limits.MAX_FIGURE_REACHES * reach
    masses = _bind_masses(cset, resolve, where)
    segments = None
    if any(c.is_centre_of_mass for c in cset.constraints):
        segments = centre_of_mass_segments(clip, masses)
    constraints = tuple(
        _bind_constraint(c, i, resolve, factor, bound, cset.units, where, segments)
        for i, c in enumerate(cset.constraints)
    )
    # The warnings about the edit that need the whole set bound (the rest, the units', come on
    # the way): `bind_constraint_set` holds them all until here.
    if segments is not None and segments.warning:
        _warn_once(clip, segments.warning)
    far = far_world_targets(constraints, clip)
    if far:
        i, k, sizes = far[0]
        more = f" (and {len(far) - 1} more)" if len(far) > 1 else ""
        detected = units()
        _warn_once(
            clip,
            f"{where + ': ' if where else ''}{json_path(['constraints', i, 'goals', k, 'target'])} "
            f"lies {sizes:.1f} times the figure's size beyond every point the figure reaches in "
            f"the clip{more}: was the set made for other units or another up axis? (the set: "
            f'"units": "{cset.units}", no up axis recorded; the clip: {detected.name}, '
            f"{detected.up} up)",
        )
    for i, k in unmeetable_own_frame_goals(constraints, skeleton_size(skel)):
        c = cset.constraints[i]
        frame = c.goals[k].frame
        named = repr(frame) if frame == c.effector else f"{frame!r} is {c.effector!r}"
        warn_once(  # whatever the clip: `batch` says it once, not once per clip
            clip,
            f"{where + ': ' if where else ''}{json_path(['constraints', i, 'goals', k])}: the "
            f"goal is in the effector's own frame ({named}), so it moves with the effector and "
            'can never be met; give "world" or another joint as its "frame"',
            log,
            about_set=True,
        )
    return BoundSet(
        constraints=constraints,
        preserve_joint_angles=cset.preserve_joint_angles,
        limits=joint_limits,
        set_to_clip=factor,
    )
