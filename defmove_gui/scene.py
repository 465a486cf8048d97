"""What the 3D view shows on the current frame, computed from the document without Qt.

Goal values live in the set's units and in their goal frame (world or a joint); the view works
in clip-world points. `goal_world` and `goal_value_for_world` convert between the two on the
current frame, so a marker drawn by `view_state` and a drag reported by the view agree exactly.
For a goal in joint F: a position goal's target is F-local (carried by F's edited pose); an
offset goal moves the effector's original F-relative position by `offset`.

A foot point's constraint (`foot_constraints`: one on a heel or toe of `solver.contacts` found
by H-Anim names, or any constraint shaped like a plant set's, whatever its joint) *plants* its
point on a frame where one of its world-frame position goals is active: `view_state` lists those
points with their goal's activity, which the view draws as a square in the activity colour
(docs/contacts.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from defmove_gui.document import Document
from solver.contacts.detect import NoFootError, foot_points
from solver.kinematics import Pose, end_site_positions, point_in_joint, to_joint_frame
from solver.sets.goals import activity, effector_trajectory, goal_track, instantaneous_goal
from solver.sets.model import BoundSet, Constraint, ConstraintSet
from solver.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class MarkerState:
    """One goal marker: (3,) clip-world points; `activity` at the current frame."""

    constraint: int
    goal: int
    position: np.ndarray
    activity: float
    effector_position: np.ndarray


@dataclass(frozen=True, eq=False)
class GizmoState:
    """The rotate gizmo of orientation goal `goal` of constraint `constraint`: at `centre` (3,)
    (the effector joint, edited pose) with the goal's target orientation `axes` (3, 3), its
    columns the target's x, y, z axes in clip-world; `activity` at the current frame."""

    constraint: int
    goal: int
    centre: np.ndarray
    axes: np.ndarray
    activity: float


@dataclass(frozen=True, eq=False)
class AimState:
    """An aim constraint on this frame: the effector point `origin` (3,), the aim axis's world
    direction `axis` (3,) unit (edited pose), `length` how far to draw it (to the nearest
    target), `wanted` (3,) the unit direction the solver pulls the axis to now, or None where
    it is not constrained (nothing active and not held, or no direction); `activity`."""

    constraint: int
    origin: np.ndarray
    axis: np.ndarray
    length: float
    wanted: np.ndarray | None
    activity: float


@dataclass(frozen=True, eq=False)
class ComState:
    """A centre-of-mass constraint on this frame: the centre of mass `position` (3,) in the
    edited pose, `original` (3,) in the original pose; `activity`; `goals` (G, 3) the goals'
    positions (clip-world) and `line` (3,) or None the held line's direction (for a balance
    constraint `{"line": up}` only the ground point counts)."""

    constraint: int
    position: np.ndarray
    original: np.ndarray
    activity: float
    goals: np.ndarray
    line: np.ndarray | None


@dataclass(frozen=True, eq=False)
class ViewState:
    """Everything the view draws for one frame (clip-world coordinates, clip units).

    `pose` (J, 3), `end_sites` (E, 3), `ghost` (J, 3) original pose, `effectors` (K, 3) one per
    constraint, `effector_activity` (K,) sum of its goals' activities clipped to 1,
    `instantaneous` (K', 3) the goals the solver pulls to (constrained constraints only),
    `planted` (P, 3) the foot points planted on this frame (edited pose) and `planted_activity`
    (P,) the activity of the goal that plants each (the largest, when goals overlap).
    """

    pose: np.ndarray
    end_sites: np.ndarray
    ghost: np.ndarray
    effectors: np.ndarray
    effector_activity: np.ndarray
    markers: list[MarkerState]
    instantaneous: np.ndarray
    planted: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    planted_activity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # v2 (issue 10): the rotate gizmo of the selected orientation goal, aims, centres of mass
    gizmo: GizmoState | None = None
    aims: tuple[AimState, ...] = ()
    centres_of_mass: tuple[ComState, ...] = ()


_FEET: dict[int, tuple[Skeleton, tuple[tuple[int, np.ndarray], ...]]] = {}


def _foot_points(skeleton: Skeleton) -> tuple[tuple[int, np.ndarray], ...]:
    """(joint, offset in clip units) of `skeleton`'s foot points by H-Anim names (none when it
    has no foot to find); computed once per skeleton."""
    hit = _FEET.get(id(skeleton))
    if hit is not None and hit[0] is skeleton:
        return hit[1]
    try:
        points = tuple((p.joint, np.asarray(p.offset, dtype=float)) for p in foot_points(skeleton))
    except NoFootError:
        points = ()
    if len(_FEET) > 8:
        _FEET.clear()
    _FEET[id(skeleton)] = (skeleton, points)
    return points


def is_contact_constraint(c: Constraint) -> bool:
    """True for a constraint shaped like a plant set's (solver.contacts.plant), on any joint:
    a point constraint on a joint point, free between its goals (hold when inactive off), with
    goals that are all world-frame positions (its contacts)."""
    return (
        c.constrain == "point"
        and not c.is_centre_of_mass
        and not c.hold_when_inactive
        and bool(c.goals)
        and all(g.kind == "position" and g.frame == "world" for g in c.goals)
    )


_CONSTRAINT_FIELDS = tuple(f.name for f in fields(Constraint) if f.name != "goals")


def only_goal_values_differ(a: ConstraintSet | None, b: ConstraintSet | None) -> bool:
    """True when set `b` is set `a` with at most some goals' values changed (a goal dragged in
    the view or typed in): the same constraints, the same goals with the same kinds, timings
    and frames. What lists constraints and goals (not their values) can keep what it shows."""
    if a is None or b is None or len(a.constraints) != len(b.constraints):
        return False
    for ca, cb in zip(a.constraints, b.constraints, strict=True):
        if ca is cb:
            continue
        if len(ca.goals) != len(cb.goals):
            return False
        for ga, gb in zip(ca.goals, cb.goals, strict=True):
            if (ga.kind, ga.timing, ga.frame, ga.extra) != (gb.kind, gb.timing, gb.frame, gb.extra):
                return False
        if any(getattr(ca, f) != getattr(cb, f) for f in _CONSTRAINT_FIELDS):
            return False
    return True


def foot_constraints(doc: Document) -> list[int]:
    """Indices of the foot points' constraints (their world-frame position goals plant the
    point): those whose effector point is one of the clip's foot points found by H-Anim names
    (joint and offset), and every contact constraint (`is_contact_constraint`), so that the
    plant constraints of joints named in Plant feet's Feet field (or `--feet`) count, also
    after the set is saved and opened again."""
    if doc.bound is None or doc.clip is None:
        return []
    feet = _foot_points(doc.clip.skeleton)
    out = []
    for k, (c, bc) in enumerate(zip(doc.cset.constraints, doc.bound.constraints, strict=True)):
        if is_contact_constraint(c):
            out.append(k)
            continue
        offset = np.asarray(bc.offset, dtype=float)
        tol = 1e-6 * max(1.0, float(np.abs(offset).max(initial=0.0)))
        if any(bc.effector == j and np.allclose(offset, o, atol=tol) for j, o in feet):
            out.append(k)
    return out


def effector_point(doc: Document, k: int, pose: Pose) -> np.ndarray:
    """(F, 3) world trajectory of constraint k's effector point in `pose`."""
    bc = doc.bound.constraints[k]  # type: ignore[union-attr]
    return effector_trajectory(bc, pose)


def goal_world(doc: Document, k: int, g: int) -> np.ndarray:
    """(3,) clip-world position of goal g of constraint k on the current frame."""
    f = doc.frame
    return position_goal_world(doc, k, g, doc.edited_pose_at(f), doc.original_pose_at(f))


def position_goal_world(doc: Document, k: int, g: int, edited: Pose, original: Pose) -> np.ndarray:
    """(3,) clip-world position of (position or offset) goal g of constraint k on the frame of
    the 1-frame poses `edited` / `original` (the twin of `rotation_goal_world`)."""
    goal = doc.bound.constraints[k].goals[g]  # type: ignore[union-attr]
    value = np.asarray(goal.value, dtype=float)  # clip units
    fi = goal.frame
    p0 = effector_point(doc, k, original)  # (1, 3)
    if fi < 0:
        world = value if goal.kind == "position" else p0[0] + value
        return np.asarray(world, dtype=float)
    local = value if goal.kind == "position" else to_joint_frame(original, fi, p0)[0] + value
    return point_in_joint(edited, fi, local)[0]


def goal_value_for_world(
    doc: Document,
    k: int,
    g: int,
    world: np.ndarray,
    frame: int | None = None,
    bound: BoundSet | None = None,
) -> tuple[float, float, float]:
    """The goal value (set units, in the goal's frame) that puts goal g of constraint k at
    `world` (3,) clip-world on `frame` (default: the current one): the inverse of `goal_world`.
    `bound` is the set the goal belongs to (default: the document's)."""
    frame = doc.frame if frame is None else frame
    bound = doc.bound if bound is None else bound
    goal = bound.constraints[k].goals[g]  # type: ignore[union-attr]
    world = np.asarray(world, dtype=float).reshape(1, 3)
    fi = goal.frame
    original = doc.original_pose_at(frame)
    bc = bound.constraints[k]  # type: ignore[union-attr]
    p0 = effector_trajectory(bc, original)
    if fi < 0:
        v = world[0] if goal.kind == "position" else world[0] - p0[0]
    else:
        local = to_joint_frame(doc.edited_pose_at(frame), fi, world)[0]
        v = local if goal.kind == "position" else local - to_joint_frame(original, fi, p0)[0]
    v = v / float(bound.set_to_clip)  # type: ignore[union-attr]
    return (float(v[0]), float(v[1]), float(v[2]))


def view_state(doc: Document) -> ViewState:
    """The view's content on the current frame."""
    f = doc.frame
    sk = doc.clip.skeleton  # type: ignore[union-attr]
    edited = doc.edited_pose_at(f)
    original = doc.original_pose_at(f)
    ends, _ = end_site_positions(sk, edited)
    t = np.array([doc.time])
    bound = doc.bound
    effectors, acts, markers, inst = [], [], [], []
    feet = set(foot_constraints(doc))
    planted, planted_act = [], []
    for k, c in enumerate(doc.cset.constraints):
        bc = bound.constraints[k]  # type: ignore[union-attr]
        eff = effector_trajectory(bc, edited)[0]
        a_goals = [float(activity(t, goal.timing)[0]) for goal in c.goals]
        effectors.append(eff)
        acts.append(min(1.0, sum(a_goals)))
        if bc.task == "orientation":  # no position to mark: the rotate gizmo (v2_state)
            continue
        for g, a in enumerate(a_goals):
            pos = position_goal_world(doc, k, g, edited, original)
            markers.append(MarkerState(k, g, pos, a, eff))
        if bc.task == "aim":
            continue  # its pull is a direction: AimState.wanted
        track = goal_track(bc, t, original)
        if track.constrained[0] and track.goal_active[0]:
            inst.append(nearest_equivalent(c, eff, instantaneous_goal(track, edited)[0]))
        if k in feet:
            plants = [
                a
                for goal, a in zip(c.goals, a_goals, strict=True)
                if goal.kind == "position" and goal.frame == "world" and a > 0.0
            ]
            if plants:
                planted.append(eff)
                planted_act.append(max(plants))
    return ViewState(
        pose=edited.p_world[0],
        end_sites=ends[0],
        ghost=original.p_world[0],
        effectors=np.array(effectors).reshape(-1, 3),
        effector_activity=np.array(acts, dtype=float),
        markers=markers,
        instantaneous=np.array(inst).reshape(-1, 3),
        planted=np.array(planted, dtype=float).reshape(-1, 3),
        planted_activity=np.array(planted_act, dtype=float),
        **v2_state(doc, edited, original, markers),
    )


def nearest_equivalent(c, effector: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(3,) the point nearest `effector` (3,) that a line or plane constraint `c` counts the
    same as `point` (3,) (a plane: the same height along its normal; a line: the same line);
    `point` itself for any other constraint. Where a line or plane goal is drawn: by its
    effector, not at the coordinates the file leaves free."""
    if c.constrain not in ("line", "plane") or c.direction is None:
        return np.asarray(point, dtype=float)
    d = np.asarray(c.direction, dtype=float)
    d = d / np.linalg.norm(d)
    g, e = np.asarray(point, dtype=float), np.asarray(effector, dtype=float)
    if c.constrain == "plane":
        return e + d * float(d @ (g - e))
    return g + d * float(d @ (e - g))


# ---------------------------------------------------------------------- v2 (issue 10)
def rotation_goal_world(doc: Document, k: int, g: int, edited: Pose, original: Pose) -> np.ndarray:
    """(3, 3) world target orientation of orientation (or turn) goal g of constraint k on the
    frame of the 1-frame poses `edited` / `original`: its rotation in the goal's frame, carried
    by the frame's edited orientation (a turn goal: applied to the original orientation)."""
    from scipy.spatial.transform import Rotation

    bc = doc.bound.constraints[k]  # type: ignore[union-attr]
    goal = bc.goals[g]
    R = Rotation.from_quat(np.asarray(goal.value, dtype=float)).as_matrix()
    fi = goal.frame
    if goal.kind == "turn":
        q0 = original.R_world[0, bc.effector]
        if fi >= 0:
            q0 = original.R_world[0, fi].T @ q0
        R = R @ q0
    return R if fi < 0 else edited.R_world[0, fi] @ R


def gizmo_goal(doc: Document) -> tuple[int, int]:
    """(constraint, goal) whose rotate gizmo is shown: the selected goal of the selected
    orientation constraint, else its goal most active on this frame; (-1, -1) for none."""
    k = doc.selection.constraint
    c = doc.constraint()
    if c is None or c.constrain != "orientation" or not c.goals:
        return -1, -1
    if 0 <= doc.selection.goal < len(c.goals):
        return k, doc.selection.goal
    t = np.array([doc.time])
    a = [float(activity(t, goal.timing)[0]) for goal in c.goals]
    return k, int(np.argmax(a))


def _shortest_arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) taking unit a onto unit b on the shortest arc."""
    cross = np.cross(a, b)
    n = float(np.linalg.norm(cross))
    angle = math.atan2(n, float(a @ b))
    if n < 1e-12:
        if a @ b > 0:
            return np.zeros(3)
        perp = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        return math.pi * perp / np.linalg.norm(perp)
    return angle * cross / n


def aim_wanted(bc, a: np.ndarray, goals_world: np.ndarray, origin: np.ndarray, d0: np.ndarray):
    """The unit direction (3,) the aim's axis is pulled to (constraint-set-v2.md): d0 turned by
    Σ a_i u_i / max(1, Σ a_i), u_i the shortest arc from d0 to the direction from `origin` to
    goal i; d0 where nothing is active (held) or None (not held); None where an active goal
    has no direction (it lies on the effector point)."""
    from scipy.spatial.transform import Rotation

    S = float(np.sum(a))
    if S <= 0.0:
        return d0 if bc.hold_when_inactive else None
    v = np.zeros(3)
    for ai, p in zip(a, goals_world, strict=True):
        if ai <= 0.0:
            continue
        d = p - origin
        n = float(np.linalg.norm(d))
        if n < 1e-9:
            return None
        v += ai * _shortest_arc(d0, d / n)
    return Rotation.from_rotvec(v / max(1.0, S)).apply(d0)


def v2_state(doc: Document, edited: Pose, original: Pose, markers: list[MarkerState]) -> dict:
    """The gizmo, aims and centres of mass of the current frame (`ViewState`'s v2 fields)."""
    from solver.files.units import skeleton_size

    t = np.array([doc.time])
    bound = doc.bound
    size = skeleton_size(doc.clip.skeleton)  # type: ignore[union-attr]
    aims, coms = [], []
    for k, c in enumerate(doc.cset.constraints):
        bc = bound.constraints[k]  # type: ignore[union-attr]
        a = np.array([float(activity(t, goal.timing)[0]) for goal in c.goals])
        act = min(1.0, float(a.sum())) if len(a) else 0.0
        pts = np.array([m.position for m in markers if m.constraint == k]).reshape(-1, 3)
        if bc.task == "aim":
            axis = np.asarray(bc.aim_axis, dtype=float)
            origin = point_in_joint(edited, bc.effector, bc.offset)[0]
            d = edited.R_world[0, bc.effector] @ axis
            d0 = original.R_world[0, bc.effector] @ axis
            dist = np.linalg.norm(pts - origin, axis=1) if len(pts) else np.zeros(0)
            length = float(dist[a > 0].min()) if (a > 0).any() else 0.15 * size
            wanted = aim_wanted(bc, a, pts, origin, d0) if len(a) else d0
            aims.append(AimState(k, origin, d, max(length, 0.05 * size), wanted, act))
        elif bc.task == "com":
            line = None
            if c.constrain == "line" and c.direction is not None:
                line = np.asarray(c.direction, dtype=float)
                line = line / np.linalg.norm(line)
            coms.append(
                ComState(
                    k,
                    effector_trajectory(bc, edited)[0],
                    effector_trajectory(bc, original)[0],
                    act,
                    pts,
                    line,
                )
            )
    gizmo = None
    gk, gg = gizmo_goal(doc)
    if gk >= 0:
        bc = bound.constraints[gk]  # type: ignore[union-attr]
        a = float(activity(t, doc.cset.constraints[gk].goals[gg].timing)[0])
        gizmo = GizmoState(
            gk,
            gg,
            edited.p_world[0, bc.effector].copy(),
            rotation_goal_world(doc, gk, gg, edited, original),
            a,
        )
    return {"gizmo": gizmo, "aims": tuple(aims), "centres_of_mass": tuple(coms)}


def trajectories(
    doc: Document, k: int, edited_pose: Pose | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Constraint k's effector over the whole clip: original (F, 3) and edited (F, 3)."""
    from solver.kinematics import forward_kinematics

    if edited_pose is None:
        edited_pose = forward_kinematics(doc.clip.skeleton, doc.edited_channels)  # type: ignore[union-attr]
    return effector_point(doc, k, doc.original_pose), effector_point(doc, k, edited_pose)  # type: ignore[arg-type]
