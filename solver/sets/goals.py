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

from solver.kinematics import Pose, point_in_joint, to_joint_frame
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


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def goal_track(constraint: BoundConstraint, times: np.ndarray, original_pose: Pose) -> GoalTrack:
    """The goal track of `constraint` at `times` (F,) seconds, from `original_pose` (F frames of
    the ORIGINAL motion, which defines the effector's original trajectory p0)."""
    times = np.asarray(times, dtype=float)
    F = times.shape[0]
    if original_pose.n_frames != F:
        raise ValueError(f"{F} times but the original pose has {original_pose.n_frames} frames")
    p0 = point_in_joint(original_pose, constraint.effector, constraint.offset)  # (F, 3) world
    if not constraint.goals:
        # The implicit goal: hold the original trajectory everywhere.
        ones = np.ones(F, dtype=bool)
        term = GoalTerm(WORLD, _readonly(np.ones(F)), _readonly(p0))
        return GoalTrack(_readonly(ones), _readonly(~ones), (term,))

    a = np.stack([activity(times, g.timing) for g in constraint.goals])  # (n, F)
    S = a.sum(axis=0)
    active = S > 0
    a_norm = a / np.maximum(1.0, S)  # ã_i
    keep = np.maximum(0.0, 1.0 - S)  # 1 - sum ã: weight left to the original trajectory
    share = np.divide(a, S, out=np.zeros_like(a), where=active)  # a_i / S, 0 where S == 0

    # Accumulate weight and weight * local point per distinct frame (world first).
    weight: dict[int, np.ndarray] = {WORLD: np.zeros(F)}
    moment: dict[int, np.ndarray] = {WORLD: np.zeros((F, 3))}
    for i, g in enumerate(constraint.goals):
        p0_local = p0 if g.frame == WORLD else to_joint_frame(original_pose, g.frame, p0)
        value = np.asarray(g.value, dtype=float)
        G_local = np.broadcast_to(value, (F, 3)) if g.kind == "position" else p0_local + value
        w_hold = keep * share[i]
        weight.setdefault(g.frame, np.zeros(F))
        moment.setdefault(g.frame, np.zeros((F, 3)))
        weight[g.frame] += w_hold + a_norm[i]
        moment[g.frame] += w_hold[:, None] * p0_local + a_norm[i][:, None] * G_local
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
        fallback = p0 if frame == WORLD else to_joint_frame(original_pose, frame, p0)
        local = np.where(w[:, None] > 0, moment[frame] / np.where(w > 0, w, 1.0)[:, None], fallback)
        terms.append(GoalTerm(frame, _readonly(w), _readonly(local)))
    constrained = active | constraint.hold_when_inactive
    return GoalTrack(_readonly(constrained), _readonly(active), tuple(terms))


def goal_tracks(bound: BoundSet, times: np.ndarray, original_pose: Pose) -> tuple[GoalTrack, ...]:
    """`goal_track` of every constraint of `bound`, in order."""
    return tuple(goal_track(c, times, original_pose) for c in bound.constraints)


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
