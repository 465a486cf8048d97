"""Goals over time: activities, goal tracks and instantaneous goals (constraint-set-v1.md).

For one constraint with original effector trajectory p0(t) (the effector point in the ORIGINAL
motion) and goals i with activities a_i(t), S = sum a_i and normalised ã_i = a_i / max(1, S),
the instantaneous goal is

    g = sum_i F_i,edited * [ (1 - sum ã) (a_i / S) p0_local_i  +  ã_i G_local_i ]

where F_i is goal i's frame (a joint, or the world), p0_local_i = F_i,orig^-1 p0 and G_local_i is
the target (position goal) or p0_local_i + offset (offset goal). With world goals this is the
spec's g = p0 + sum a_i (G_i - p0), divided by S where S > 1; with one mobile frame F it is the
blend in F's local coordinates carried by F's edited pose.

A `GoalTrack` stores g as weighted points fixed in frames (`GoalTerm`s, one per distinct frame),
so the solver re-evaluates g in the edited pose on every iteration without redoing the blend
(`instantaneous_goal` here; solver.ik.problem packs the terms for the compiled kernels).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from solver.kinematics import Pose, point_in_joint, to_joint_frame
from solver.readonly import readonly
from solver.sets.model import BoundConstraint, BoundSet

WORLD = -1

# Frame times are i * frame_time in floating point (3 * 0.1 = 0.30000000000000004): a step edge
# (a zero-length ramp) counts times within this many seconds as on the plateau, so [0, 0, T, T]
# with T the clip's duration covers its last frame.
STEP_TOLERANCE_S = 1e-9


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def activity(t: np.ndarray, timing: Sequence[float]) -> np.ndarray:
    """Activity (F,) in [0, 1] of a goal with `timing` [t0, t1, t2, t3] at times `t` (F,) seconds.

    0 for t <= t0, smoothstep 3s² - 2s³ with s = (t - t0) / (t1 - t0) on [t0, t1], 1 on [t1, t2],
    the mirror cubic on [t2, t3], 0 for t >= t3. The plateau wins where a ramp has zero length:
    with t0 == t1 the activity is 1 from t1 on, with t2 == t3 it is 1 up to t2.
    """
    t = np.asarray(t, dtype=float)
    t0, t1, t2, t3 = (float(x) for x in timing)
    # A ramp shorter than the step tolerance is a step (dividing by it would overflow).
    if t1 - t0 > STEP_TOLERANCE_S:
        rise = _smoothstep((t - t0) / (t1 - t0))
    else:
        rise = (t >= t1 - STEP_TOLERANCE_S).astype(float)
    if t3 - t2 > STEP_TOLERANCE_S:
        fall = _smoothstep((t3 - t) / (t3 - t2))
    else:
        fall = (t <= t2 + STEP_TOLERANCE_S).astype(float)
    # With t0 <= t1 <= t2 <= t3 at most one of the two ramps is below 1 at any time.
    return np.minimum(rise, fall)


def activity_span(t: np.ndarray, timing: Sequence[float]) -> slice:
    """The frames of ascending times `t` (F,) outside which a goal with `timing` is inactive:
    those within [t0, t3] and the step tolerance around it (`activity` is exactly 0 on the
    others). A goal's ramps and plateau are short beside a long clip: the foot plant of CMU
    jump played four times (11 008 frames, 208 goals) makes 2.3 million activities, 36 000 of
    them on the goals' spans."""
    t0, t3 = float(timing[0]), float(timing[3])
    lo = int(np.searchsorted(t, t0 - STEP_TOLERANCE_S, side="left"))
    hi = int(np.searchsorted(t, t3 + STEP_TOLERANCE_S, side="right"))
    return slice(lo, max(lo, hi))


def activity_spans(t: np.ndarray, goals: Sequence) -> tuple[slice, ...]:
    """`activity_span` of each of `goals` (each with a `timing`) at times `t` (F,) where they
    ascend; every frame for each where they do not (the spans need sorted times)."""
    if len(t) > 1 and not np.all(t[1:] >= t[:-1]):
        return tuple(slice(0, len(t)) for _ in goals)
    return tuple(activity_span(t, g.timing) for g in goals)


@dataclass(frozen=True, eq=False)
class GoalTerm:
    """One weighted point fixed in a frame.

    `frame` joint index carrying the point, -1 for the world; `weight` (F,) >= 0;
    `local_point` (F, 3) the point in that frame's coordinates (world coordinates when frame is
    -1), clip units.
    """

    frame: int
    weight: np.ndarray
    local_point: np.ndarray


@dataclass(frozen=True, eq=False)
class GoalTrack:
    """The instantaneous goal of one constraint on F frames, as weighted points in frames.

    `constrained` (F,) bool: the constraint has rows on this frame (sum of activities > 0, or
    hold_when_inactive, or no goals at all); `goal_active` (F,) bool: sum of activities > 0 (an
    edit is happening); `terms` at most one per distinct frame. The weights are >= 0 and sum to 1
    on every frame; where the constraint is not constrained they reduce to the original
    trajectory in the world (a defined value for display, not a goal the solver must meet).
    """

    constrained: np.ndarray
    goal_active: np.ndarray
    terms: tuple[GoalTerm, ...]

    @property
    def n_frames(self) -> int:
        return int(self.constrained.shape[0])

    def frames(self, index: np.ndarray | slice) -> GoalTrack:
        """The same track on a subset of its frames (`index` into the F frames)."""
        return GoalTrack(
            self.constrained[index],
            self.goal_active[index],
            tuple(GoalTerm(t.frame, t.weight[index], t.local_point[index]) for t in self.terms),
        )


def _activities(constraint: BoundConstraint, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """(a (G, F) activities, S (F,) their sum, constrained (F,), goal_active (F,), spans (G,)
    slices) of `constraint`'s goals at `times` (F,): constrained where S > 0 or
    hold_when_inactive, or on every frame for a constraint without goals (its implicit goal);
    goal i's activity is 0 outside spans[i] (`activity_spans`)."""
    F = times.shape[0]
    if not constraint.goals:
        ones = np.ones(F, dtype=bool)
        return np.zeros((0, F)), np.zeros(F), ones, ~ones, ()
    spans = activity_spans(times, constraint.goals)
    a = np.zeros((len(spans), F))
    for i, (g, span) in enumerate(zip(constraint.goals, spans, strict=True)):
        a[i, span] = activity(times[span], g.timing)
    S = a.sum(axis=0)
    active = S > 0
    return a, S, active | constraint.hold_when_inactive, active, spans


def goal_track(constraint: BoundConstraint, times: np.ndarray, original_pose: Pose) -> GoalTrack:
    """The goal track of `constraint` at `times` (F,) seconds, from `original_pose` (F frames of
    the ORIGINAL motion, which defines the effector's original trajectory p0)."""
    times = np.asarray(times, dtype=float)
    F = times.shape[0]
    if original_pose.n_frames != F:
        raise ValueError(f"{F} times but the original pose has {original_pose.n_frames} frames")
    if constraint.task not in ("point", "com"):
        raise ValueError(f"{constraint.name!r} is an {constraint.task} constraint: no point goals")
    p0 = effector_trajectory(constraint, original_pose)  # (F, 3) world
    a, S, constrained, active, spans = _activities(constraint, times)  # a (n, F)
    if not constraint.goals:
        # The implicit goal: hold the original trajectory everywhere.
        term = GoalTerm(WORLD, readonly(np.ones(F)), readonly(p0))
        return GoalTrack(readonly(constrained), readonly(active), (term,))

    keep = np.maximum(0.0, 1.0 - S)  # 1 - sum ã: weight left to the original trajectory

    # Accumulate weight and weight * local point per distinct frame (world first), each goal on
    # its span only: elsewhere it adds zeros.
    weight: dict[int, np.ndarray] = {WORLD: np.zeros(F)}
    moment: dict[int, np.ndarray] = {WORLD: np.zeros((F, 3))}
    local_p0 = {WORLD: p0}  # p0 in each goal frame's original coordinates (F, 3)
    for i, (g, span) in enumerate(zip(constraint.goals, spans, strict=True)):
        if g.frame not in local_p0:
            local_p0[g.frame] = to_joint_frame(original_pose, g.frame, p0)
        p0_local = local_p0[g.frame][span]
        value = np.asarray(g.value, dtype=float)
        G_local = value if g.kind == "position" else p0_local + value  # (3,) or (k, 3)
        a_i, S_i = a[i, span], S[span]
        a_norm = a_i / np.maximum(1.0, S_i)  # ã_i
        share = np.divide(a_i, S_i, out=np.zeros_like(a_i), where=active[span])  # a_i / S
        w_hold = keep[span] * share
        weight.setdefault(g.frame, np.zeros(F))
        moment.setdefault(g.frame, np.zeros((F, 3)))
        weight[g.frame][span] += w_hold + a_norm
        moment[g.frame][span] += w_hold[:, None] * p0_local + a_norm[:, None] * G_local
    # Where no goal is active the weight goes to the original trajectory in the world: the
    # hold goal when hold_when_inactive, otherwise only a defined value for unconstrained frames.
    idle = ~active
    weight[WORLD][idle] += 1.0
    moment[WORLD][idle] += p0[idle]

    terms = []
    for frame, w in weight.items():
        if not w.any():
            continue  # e.g. no world goal and no idle frame
        # Where a term has no weight its point is irrelevant; the original trajectory (in that
        # frame) keeps it finite and smooth.
        fallback = local_p0[frame]
        local = np.where(w[:, None] > 0, moment[frame] / np.where(w > 0, w, 1.0)[:, None], fallback)
        terms.append(GoalTerm(frame, readonly(w), readonly(local)))
    return GoalTrack(readonly(constrained), readonly(active), tuple(terms))


def effector_trajectory(constraint: BoundConstraint, pose: Pose) -> np.ndarray:
    """(F, 3) world positions of a point or centre-of-mass constraint's effector in `pose`: the
    effector point, or the mass-weighted mean of the segment centres."""
    if constraint.task == "com":
        joints = np.asarray(constraint.com_joints, dtype=np.int64)
        centres = np.asarray(constraint.com_points, dtype=float).reshape(-1, 3, 1)
        weights = np.asarray(constraint.com_weights, dtype=float)
        # Every segment's centre at once (F, S, 3), then summed in segment order.
        points = pose.p_world[:, joints] + (pose.R_world[:, joints] @ centres)[..., 0]
        x = np.zeros((pose.n_frames, 3))
        for s, w in enumerate(weights):
            x += w * points[:, s]
        return x
    return point_in_joint(pose, constraint.effector, constraint.offset)


def track(constraint: BoundConstraint, times: np.ndarray, original_pose: Pose):
    """The track of any constraint: `goal_track` (point, centre of mass), `orientation_track`
    or `aim_track`."""
    if constraint.task == "orientation":
        return orientation_track(constraint, times, original_pose)
    if constraint.task == "aim":
        return aim_track(constraint, times, original_pose)
    return goal_track(constraint, times, original_pose)


def goal_tracks(bound: BoundSet, times: np.ndarray, original_pose: Pose) -> tuple:
    """`track` of every constraint of `bound`, in order."""
    return tuple(track(c, times, original_pose) for c in bound.constraints)


def _rotation_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) of a unit quaternion [x, y, z, w] (scalar last)."""
    return Rotation.from_quat(np.asarray(q, dtype=float)).as_matrix()


def orientation_blend(
    q0: np.ndarray, kinds: Sequence[str], rotations: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """The instantaneous orientation goal (F, 3, 3) of constraint-set-v2.md: q0 (F, 3, 3) the
    effector's original orientation (in the goals' frame), goal i of `kinds[i]` ("orientation":
    target `rotations[i]`; "turn": `rotations[i]` · q0) with quaternion `rotations` (G, 4)
    [x, y, z, w] and activities a (G, F): v_i = log(Q_i q0⁻¹), v = Σ a_i v_i / max(1, Σ a_i),
    q = exp(v) q0."""
    F = q0.shape[0]
    v = np.zeros((F, 3))
    S = a.sum(axis=0) if len(kinds) else np.zeros(F)
    for i, kind in enumerate(kinds):
        Rg = _rotation_matrix(rotations[i])
        Q = np.broadcast_to(Rg, (F, 3, 3)) if kind == "orientation" else Rg @ q0
        v += a[i][:, None] * Rotation.from_matrix(Q @ np.swapaxes(q0, 1, 2)).as_rotvec()
    v /= np.maximum(1.0, S)[:, None]
    return Rotation.from_rotvec(v).as_matrix() @ q0


@dataclass(frozen=True, eq=False)
class OrientationTrack:
    """The instantaneous orientation goal of one orientation constraint on F frames:
    `target` (F, 3, 3) in the coordinates of joint `frame` (-1: the world), carried to the world
    by that joint's edited orientation; `constrained`, `goal_active` as in `GoalTrack`. Where
    nothing is active the target is the original orientation (held if hold_when_inactive)."""

    constrained: np.ndarray
    goal_active: np.ndarray
    frame: int
    target: np.ndarray
    terms: tuple = ()


def orientation_track(
    constraint: BoundConstraint, times: np.ndarray, original_pose: Pose
) -> OrientationTrack:
    """The `OrientationTrack` of `constraint` at `times` (F,) from `original_pose` (F frames of
    the ORIGINAL motion). Its goals share one frame (binding refuses mixed frames)."""
    times = np.asarray(times, dtype=float)
    frames = {g.frame for g in constraint.goals}
    if len(frames) > 1:
        raise ValueError(f"the goals of {constraint.name!r} are in different frames {frames}")
    frame = frames.pop() if frames else WORLD
    R_e = original_pose.R_world[:, constraint.effector]
    q0 = R_e if frame == WORLD else np.swapaxes(original_pose.R_world[:, frame], 1, 2) @ R_e
    a, _, constrained, active, _ = _activities(constraint, times)
    kinds = [g.kind for g in constraint.goals]
    rotations = np.array([g.value for g in constraint.goals], dtype=float).reshape(-1, 4)
    target = orientation_blend(q0, kinds, rotations, a)
    return OrientationTrack(
        readonly(constrained), readonly(active), frame, readonly(np.ascontiguousarray(target))
    )


@dataclass(frozen=True, eq=False)
class AimTrack:
    """The aim goals of one aim constraint on F frames: `d0` (F, 3) the aim axis's original
    world direction; `terms` one per goal, its point (the goal's position, fixed in its frame)
    with weight a_i / max(1, Σ a); `constrained`, `goal_active` as in `GoalTrack`. The direction
    on a frame is exp(Σ w_i u_i) d0, u_i taking d0 onto the direction from the effector point to
    goal i (solver.ik.kernels.aim_blend, in the edited pose)."""

    constrained: np.ndarray
    goal_active: np.ndarray
    d0: np.ndarray
    terms: tuple[GoalTerm, ...]


def aim_track(constraint: BoundConstraint, times: np.ndarray, original_pose: Pose) -> AimTrack:
    """The `AimTrack` of `constraint` at `times` (F,) from `original_pose`."""
    times = np.asarray(times, dtype=float)
    F = times.shape[0]
    axis = np.asarray(constraint.aim_axis, dtype=float)
    d0 = original_pose.R_world[:, constraint.effector] @ (axis / np.linalg.norm(axis))
    a, S, constrained, active, _ = _activities(constraint, times)
    share = a / np.maximum(1.0, S)
    terms = tuple(
        GoalTerm(
            g.frame,
            readonly(np.ascontiguousarray(share[i])),
            readonly(np.ascontiguousarray(np.broadcast_to(np.asarray(g.value, float), (F, 3)))),
        )
        for i, g in enumerate(constraint.goals)
    )
    return AimTrack(readonly(constrained), readonly(active), readonly(d0), terms)


def instantaneous_goal(track: GoalTrack, pose: Pose) -> np.ndarray:
    """World goal (F, 3): sum over terms of weight * (R_world[frame] @ local_point + p_world[frame])
    in `pose` (the EDITED pose while solving, F frames); frame -1 means already world."""
    if pose.n_frames != track.n_frames:
        raise ValueError(f"track has {track.n_frames} frames but the pose {pose.n_frames}")
    g = np.zeros((track.n_frames, 3))
    for term in track.terms:
        if term.frame == WORLD:
            world = term.local_point
        else:
            world = point_in_joint(pose, term.frame, term.local_point)
        g += term.weight[:, None] * world
    return g
