"""The prepared problem: a bound constraint set on a clip as the plain arrays the compiled
kernels read (solver.ik.kernels), built once per set and solved many times.

Unknowns belong to the recruited joints. A joint with three rotation channels and no limit
turns by a rotation increment about its own axes (a "free row": no gimbal lock); its result is
written back as Euler angles in its own order, continuous with the original. A limited joint,
or one with fewer rotation channels, keeps its Euler channels (radians) as unknowns; a recruited
root's position channels are unknowns in clip units.

The least-squares metric, damping and preservation work on scaled unknowns: radians, and root
translation in units of `translation_scale` x size, so a solve does not depend on the clip's
length unit (with raw units a metre clip made root translation 20x cheaper than a CMU-unit clip,
and the pivot of the whole body about both held feet oscillated; docs/solver.md).
"""

from __future__ import annotations

import operator
import threading
import weakref
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from solver.clip import Clip
from solver.files.units import skeleton_size
from solver.kinematics import Pose, chains_mask, forward_kinematics, point_in_joint
from solver.readonly import readonly
from solver.sets.goals import (
    WORLD,
    AimTrack,
    OrientationTrack,
    activity,
    activity_spans,
    goal_track,
    goal_tracks,
)
from solver.sets.model import BoundConstraint, BoundSet
from solver.skeleton import Skeleton

from . import kernels as kn
from .layout_kernels import fk_plan_arrays

# The most passes between the first and the final one that SolverSettings accepts.
MAX_SWITCH_PASSES = 8


@dataclass(frozen=True)
class SolverSettings:
    """Iteration parameters. Lengths are fractions of the skeleton size, angles radians; each
    field's comment says what it sets (docs/solver.md says why)."""

    #: The cap on iterations of one frame.
    max_iterations: int = 200
    #: The longest error a constraint may ask for in one iteration.
    error_clamp: float = 0.2
    #: The error below which a constraint is met.
    tolerance: float = 1e-6
    #: The error change below which a frame has stopped progressing.
    variation_tolerance: float = 1e-6
    #: The relative rank threshold of the projectors and the inverses.
    rank_tolerance: float = 1e-6
    #: ε of the damping (Maciejewski–Klein): the smallest singular value below which a level is
    #: damped.
    damping_epsilon: float = 0.01
    #: λ_max of the damping, reached as the smallest singular value goes to 0.
    damping_max: float = 0.04
    #: α of joint-angle preservation.
    preservation_gain: float = 0.5
    #: The bound of the joint-limit clamping loop.
    max_limit_loops: int = 8
    #: The largest change of one unknown per level and iteration (root translation: a fraction
    #: of the size).
    max_step: float = 0.4
    #: The same bound for the preservation step.
    max_preservation_step: float = 0.2
    #: The preservation step below which preservation counts as converged.
    preservation_tolerance: float = 1e-3
    #: The final steps of a frame that stalled.
    polish_iterations: int = 6
    #: The root translation (a fraction of the size) that weighs like one radian.
    translation_scale: float = 0.02
    #: σ, in seconds, of the low-pass of the first pass's edit that the final pass preserves
    #: (0: one pass).
    smoothing_seconds: float = 0.05
    #: The Levenberg-Marquardt factor a level's damping starts at when its error grows
    #: (solver.ik.kernels).
    error_damping: float = 0.5
    #: The length that one radian of an orientation or aim error weighs like. The rows of angle
    #: tasks are angles times it, so that tolerances, clamping and a level's compromise between
    #: a point and an angle are in one unit (0.1: a hand's length on a human figure).
    angle_length: float = 0.1
    #: The share of a frame's normal preservation offset (the part of target - theta in the
    #: span of the task rows, which no preservation step can reduce) that the next frame of the
    #: run subtracts from its own preservation error (1: all of it; 0: none).
    preservation_hold: float = 1.0
    #: The share of the offset just measured in the one carried on, the rest being the offset
    #: carried so far (1: the frame before's alone). Where an unmet level's rows let
    #: preservation through, the pose follows the held offset, and a whole hold oscillates with
    #: period 2; in (0, 1].
    hold_blend: float = 0.8
    #: How much of the smoothed target's motion the final pass's continuation follows: a frame
    #: starts from its target plus what the frame before added to its own target (1), or from
    #: its original pose plus the frame before's edit (0).
    follow_target: float = 1.0
    #: How strongly the final pass pulls the levels towards the low-passed first-pass edit where
    #: the first pass pops (breaks the smoothness rule beyond the original's own jerk). The pull
    #: on a level is pop_pull × its squared first-pass error on the frame (a level the first
    #: pass met is not pulled), and it fades along the directions that can fix that error, so
    #: an unmet level's optimum gives way only where it jumps between branches (0: every level
    #: at its own optimum).
    pop_pull: float = 300.0
    #: Where a constraint stops or starts acting within a run (a goal ending with no ramp and
    #: nothing held after it, as a planted foot point's lift-off; a goal switching on), the
    #: seconds over which the final pass eases the pose: after a stop, the offset of the frame
    #: before's pose from its target fades out of the target, on the constraint's switch
    #: unknowns (its recruited ones and those of its level's constraints that share one and
    #: stay on: `PreparedEdit._switches`); around a start, the pass before's offset at that
    #: frame fades in before it and out after it, on those unknowns (less the root's where a
    #: constraint also stops at that frame); smoothsteps, instead of a change within a frame
    #: (0: none).
    switch_seconds: float = 0.1
    #: The passes added between the first and the final one on a run where a constraint stops
    #: or starts acting (`PreparedEdit._switches`): each solves the run as the final pass does
    #: with the pass before it in the first pass's place (its low-passed edit preserved, its
    #: pose eased towards at an engage, its pops pulled at with the first pass's weights), and
    #: the final pass follows the last one. A switch's correction, which the final pass makes
    #: within a frame or two, is thereby low-passed too (0: none; at most MAX_SWITCH_PASSES).
    switch_passes: int = 2

    def __post_init__(self) -> None:
        # Outside (0, 1] the blend never takes a new offset in, or makes the period-2 mode grow.
        if not 0.0 < self.hold_blend <= 1.0:
            raise ValueError(f"hold_blend must be in (0, 1], got {self.hold_blend}")
        # Below 0 the easing would run over a single frame: worse than none.
        if not self.switch_seconds >= 0.0 or not np.isfinite(self.switch_seconds):
            raise ValueError(f"switch_seconds must be 0 or more, got {self.switch_seconds}")
        # Each pass costs the run's solve again, and beyond two they help no more (measured
        # halting as the final pass: 4 between, the arm switches 235 joint-frames beyond the
        # rule against 221 with 2).
        got = self.switch_passes
        try:
            whole = not isinstance(got, bool) and operator.index(got) == got
        except TypeError:
            whole = False
        if not whole or not 0 <= got <= MAX_SWITCH_PASSES:
            raise ValueError(
                f"switch_passes must be a whole number from 0 to {MAX_SWITCH_PASSES}, got {got!r}"
            )


def settings_vector(st: SolverSettings, size: float, preserve: bool) -> np.ndarray:
    """The kernels' settings array (kernels.N_SETTINGS,), lengths in clip units."""
    v = np.zeros(kn.N_SETTINGS)
    v[kn.S_MAX_IT] = st.max_iterations
    v[kn.S_POLISH] = st.polish_iterations
    v[kn.S_TOL] = st.tolerance
    v[kn.S_VTOL] = st.variation_tolerance
    v[kn.S_PTOL] = st.preservation_tolerance
    v[kn.S_CLAMP] = st.error_clamp
    v[kn.S_RTOL] = st.rank_tolerance
    v[kn.S_ATOL] = 1e-12 * size
    v[kn.S_EPS] = st.damping_epsilon * size
    v[kn.S_LAM] = st.damping_max * size
    v[kn.S_ALPHA] = st.preservation_gain
    v[kn.S_MAX_STEP] = st.max_step
    v[kn.S_MAX_PSTEP] = st.max_preservation_step
    v[kn.S_LIMIT_LOOPS] = st.max_limit_loops
    v[kn.S_PRESERVE] = 1.0 if preserve else 0.0
    v[kn.S_SIZE] = size
    v[kn.S_LM] = st.error_damping
    v[kn.S_HOLD] = st.preservation_hold
    v[kn.S_PULL] = st.pop_pull
    v[kn.S_HOLD_BLEND] = st.hold_blend
    return v


# The first of the two passes (solver.ik.edit) only feeds the low-pass filter whose output the
# final pass preserves: its task tolerances can be far looser than the final pass's, whose
# result is the clip, and it needs no polish (a Gaussian of σ = 50 ms averages a hundred-fold
# looser halting point away; the final pass meets every tolerance). The preservation tolerance
# stays: a first pass halted early on preservation moved the final pass's start enough, on the
# fair1 reach near full arm extension, to leave one frame's level-2 goal unmet.
FIRST_PASS_TOLERANCE_FACTOR = 100.0
FIRST_PASS_PRESERVATION_FACTOR = 1.0


def first_pass_settings(v: np.ndarray) -> np.ndarray:
    """The first pass's settings vector from the final pass's `v` (kernels.N_SETTINGS,): the
    tolerance and the variation tolerance x `FIRST_PASS_TOLERANCE_FACTOR`, the preservation
    tolerance x `FIRST_PASS_PRESERVATION_FACTOR`, no polish."""
    v = v.copy()
    v[kn.S_TOL] *= FIRST_PASS_TOLERANCE_FACTOR
    v[kn.S_VTOL] *= FIRST_PASS_TOLERANCE_FACTOR
    v[kn.S_PTOL] *= FIRST_PASS_PRESERVATION_FACTOR
    v[kn.S_POLISH] = 0.0
    return v


def recruited_columns(skeleton: Skeleton, constraint: BoundConstraint) -> np.ndarray:
    """Clip columns a constraint may move: its recruited joints' rotation channels, plus the
    position channels of a recruited root."""
    cols: list[int] = []
    for j in constraint.recruit_joints:
        cols.extend(skeleton.rotation_columns[j])
        if skeleton.parents[j] < 0:
            cols.extend(int(c) for c in skeleton.position_columns[j] if c >= 0)
    return np.array(sorted(set(cols)), dtype=np.int64)


def clamp_limits(channels: np.ndarray, limits) -> np.ndarray:
    """(F, C) channels with every limited column clamped into its range (a copy)."""
    out = np.array(channels, dtype=float)
    for c, (lo, hi) in limits.items():
        out[:, c] = np.clip(out[:, c], lo, hi)
    return out


def solver_values(skeleton: Skeleton, channels_deg: np.ndarray) -> np.ndarray:
    """(F, C) clip channels (degrees) -> (F, C + 1) solver values: rotations in radians,
    positions unchanged, plus a zero pad column (index C) read by missing rotation slots."""
    out = np.zeros((channels_deg.shape[0], skeleton.n_channels + 1))
    # np.radians multiplies by the same π / 180: one product, not a gather and a scatter
    out[:, :-1] = channels_deg * np.where(skeleton.channel_is_rotation, np.pi / 180.0, 1.0)
    return out


@dataclass(frozen=True, eq=False)
class FKPlan:
    """FK of the joints that matter, in topological order (see solver.ik.kernels), and the
    unknowns: `columns` (n,) clip columns (sorted), `joints` (M,) the evaluated joints.

    A recruited joint with three rotation channels and no joint limit is a free row
    (`free_rot` (M,) bool): its unknowns are a rotation increment about its own axes
    (`free_idx` (M, 3), dof_slot 6-8) instead of its Euler channels, so that no recruited
    joint has a gimbal lock. A limited joint keeps its channels: its limits are on them.
    """

    columns: np.ndarray
    joints: np.ndarray
    parent: np.ndarray
    offset: np.ndarray
    rot_col: np.ndarray
    rot_axis: np.ndarray
    pos_col: np.ndarray
    dof_col: np.ndarray
    dof_row: np.ndarray
    dof_slot: np.ndarray
    moves: np.ndarray
    free_rot: np.ndarray
    free_idx: np.ndarray
    joint_row: np.ndarray  # (J,) each skeleton joint's row, -1 where not evaluated

    @staticmethod
    def build(
        skeleton: Skeleton, columns: np.ndarray, needed: set[int], limited: frozenset = frozenset()
    ) -> FKPlan:
        """The plan for unknown `columns`, the `needed` joints (effectors, goal frames) and the
        `limited` clip columns (joints with any of them keep Euler-channel unknowns): the
        evaluated joints are the needed ones, the unknowns' joints and their ancestors, in
        skeleton (topological) order; a free row has three rotation channels, all unknowns,
        none limited (solver.ik.layout_kernels.fk_plan_arrays)."""
        columns = np.unique(np.asarray(columns, dtype=np.int64))
        needed_mask = np.zeros(skeleton.n_joints, dtype=np.bool_)
        needed_mask[list(needed)] = True
        limited_mask = np.zeros(skeleton.n_channels + 1, dtype=np.bool_)
        limited_mask[list(limited)] = True
        slot_cols, slot_axes = skeleton.rotation_slots
        ok, joints, row, parent, offset, rot_col, rot_axis, pos_col, *dofs = fk_plan_arrays(
            skeleton.parents,
            skeleton.offsets,
            slot_cols,
            slot_axes,
            skeleton.position_columns,
            skeleton.channel_joint,
            skeleton.channel_is_rotation,
            skeleton.channel_axis,
            columns,
            needed_mask,
            limited_mask,
        )
        if not ok:
            raise ValueError("only root position channels can be unknowns")
        dof_row, dof_slot, moves, free_rot, free_idx = dofs
        return FKPlan(
            columns=columns,
            joints=joints,
            parent=parent,
            offset=offset,
            rot_col=rot_col,
            rot_axis=rot_axis,
            pos_col=pos_col,
            dof_col=columns.copy(),
            dof_row=dof_row,
            dof_slot=dof_slot,
            moves=moves,
            free_rot=free_rot,
            free_idx=free_idx,
            joint_row=row,
        )

    def row(self, joint: int) -> int:
        """The plan's row of `joint` (an index into `joints`); KeyError if it is not evaluated."""
        r = int(self.joint_row[joint]) if 0 <= joint < self.joint_row.size else -1
        if r < 0:
            raise KeyError(f"joint {joint} is not evaluated by this plan")
        return r

    def fk_args(self) -> tuple:
        return (self.parent, self.offset, self.rot_col, self.rot_axis, self.pos_col)


@dataclass(frozen=True, eq=False)
class Problem:
    """A bound set on a clip as kernel arrays, over the clip's active frames only.

    `active` (F,) bool: frames where some goal is active (the frames to solve); `frames` (A,)
    int64 those frames in order and `row_of` (F,) int64 each frame's row among them (-1 where
    not active): every per-frame array has one row per active frame, and the kernels' frame
    index (`f` in solver.ik.kernels, where the arrays are described as (F, ...)) is that row
    (`rows`), so that a short edit of a long clip costs what the edit covers. `base_values`
    (A, V) the original frames as solver values with every limited channel clamped into its
    range; `theta0` (A, n) their unknowns (the start and the preservation target);
    `active_pose` the FK of the original on the active frames (what the goal tracks are made
    from, kept for `retarget`); the rest is described in solver.ik.kernels.
    """

    clip: Clip
    bound: BoundSet
    settings: SolverSettings
    size: float
    plan: FKPlan
    active: np.ndarray
    frames: np.ndarray
    row_of: np.ndarray
    base_values: np.ndarray
    theta0: np.ndarray
    bounds: tuple
    task_args: tuple
    st: np.ndarray
    active_pose: Pose

    def rows(self, frames: np.ndarray) -> np.ndarray:
        """The rows (k,) of active `frames` (k,) in the per-frame arrays (ValueError if one is
        not active)."""
        rows = self.row_of[frames]
        if (rows < 0).any():
            raise ValueError(f"frames {np.asarray(frames)[rows < 0].tolist()} are not active")
        return rows

    def row(self, frame: int) -> int:
        """The row of one active `frame` (see `rows`)."""
        row = int(self.row_of[frame])
        if row < 0:
            raise ValueError(f"frame {frame} is not active")
        return row

    @property
    def lower(self) -> np.ndarray:
        return self.bounds[0]

    @property
    def upper(self) -> np.ndarray:
        return self.bounds[1]

    @property
    def n(self) -> int:
        return int(self.plan.columns.size)

    @property
    def n_levels(self) -> int:
        return int(self.task_args[6].size - 1)

    @property
    def error_unit(self) -> np.ndarray:
        """(K,) divisors from the kernels' errors to the reported ones: the set's length unit
        for point and centre-of-mass constraints (`set_to_clip`), degrees for orientation and
        aim (whose rows are radians times `task_scale`)."""
        kind, scale = self.task_args[13], self.task_args[14]
        angle = (kind == kn.KIND_ORIENTATION) | (kind == kn.KIND_AIM)
        return np.where(angle, scale / np.degrees(1.0), self.bound.set_to_clip)

    def kernel_args(self, first_pass: bool = False) -> tuple:
        """The arguments of kernels.solve_span after (frames, carry, lm, hold, seen, target,
        pull_target, pull_w, follow): the original frames, their unknowns, and the bounds, plan
        and tasks tuples (solver.ik.kernels), and the settings vector: the first pass's
        (`first_pass_settings`) if `first_pass`."""
        p = self.plan
        plan = (*p.fk_args(), p.free_rot, p.free_idx, p.dof_col, p.dof_row, p.dof_slot, p.moves)
        st = first_pass_settings(self.st) if first_pass else self.st
        return (self.base_values, self.theta0, self.bounds, plan, self.task_args, st)

    def retarget(self, bound: BoundSet) -> Problem | None:
        """This problem with the goal values of `bound`, or None where `bound` differs from
        this problem's set in more than goal values (`goal_values_only`): what a drag changes.
        Only the changed constraints' goal tracks are recomputed, by the same code as
        `build_problem` from the same inputs, so the result is identical to building anew."""
        old = self.bound
        if not goal_values_only(old, bound):
            return None
        changed = [
            k
            for k, (a, b) in enumerate(zip(old.constraints, bound.constraints, strict=True))
            if any(
                not np.array_equal(ga.value, gb.value)
                for ga, gb in zip(a.goals, b.goals, strict=True)
            )
        ]
        if not changed:
            return replace(self, bound=bound)
        if any(bound.constraints[k].task not in ("point", "com") for k in changed):
            return None  # an orientation's target or an aim's terms: build anew
        pose = self.active_pose
        term_start, term_point = self.task_args[8], self.task_args[11].copy()
        for k in changed:
            track = goal_track(bound.constraints[k], self.clip.times[self.frames], pose)
            t0 = int(term_start[k])
            if len(track.terms) != int(term_start[k + 1]) - t0:
                return None  # the terms' layout changed after all: build anew
            for t, term in enumerate(track.terms):
                term_point[:, t0 + t] = term.local_point
        task_args = (*self.task_args[:11], term_point, *self.task_args[12:])
        return replace(self, bound=bound, task_args=task_args)

    def unknowns(self, frame: int, channels: np.ndarray) -> np.ndarray:
        """theta (n,) of a pose of `frame` given as clip channels (C,): the inverse of
        `channels` (a free row's ω is the offset that turns its original rotation onto the
        pose's)."""
        sk = self.clip.skeleton
        plan = self.plan
        channels = np.asarray(channels, dtype=float)
        cols = plan.columns
        rot = sk.channel_is_rotation[cols]
        theta = np.where(rot, np.radians(channels[cols]), channels[cols])
        original = clamp_limits(self.clip.channels[frame : frame + 1], self.bound.limits)
        kn.free_row_offsets(
            solver_values(sk, channels[None])[0],
            solver_values(sk, original)[0],
            plan.rot_col,
            plan.rot_axis,
            plan.free_rot,
            plan.free_idx,
            theta,
        )
        return theta

    def channels(self, frames: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Clip channels (k, C) of active `frames` (k,) with solved unknowns `theta` (k, n):
        the original (limits clamped) elsewhere; a channel the solve left exactly at its start
        keeps its exact original text (no degree-radian round trip). A free row's rotation
        exp([ω]x) R0 is written back as Euler angles in its own order, continuous with the
        original (kernels.write_back, which releases the GIL)."""
        out = clamp_limits(self.clip.channels[frames], self.bound.limits)
        theta = np.ascontiguousarray(theta, dtype=float)
        kn.write_back(theta, self.theta0[self.rows(frames)], *self._write_back_args, out)
        return out

    @cached_property
    def _write_back_args(self) -> tuple:
        """kernels.write_back's arrays after (theta, theta0): cols, is_rot, free_cols,
        free_idx, free_axes, lower, upper."""
        sk = self.clip.skeleton
        plan = self.plan
        slot_cols, slot_axes = sk.rotation_slots
        free_joints = plan.joints[plan.free_rot]  # free rows have three rotation channels
        lower, upper = channel_limits(sk.n_channels, self.bound.limits)
        return (
            plan.columns,
            np.ascontiguousarray(sk.channel_is_rotation[plan.columns], dtype=np.bool_),
            np.ascontiguousarray(slot_cols[free_joints]),
            np.ascontiguousarray(plan.free_idx[plan.free_rot], dtype=np.int64).reshape(-1, 3),
            np.ascontiguousarray(slot_axes[free_joints]),
            lower,
            upper,
        )


def channel_limits(n_channels: int, limits) -> tuple[np.ndarray, np.ndarray]:
    """Each clip column's range (C,) in clip values (degrees / clip units; ±inf: none)."""
    lower = np.full(n_channels, -np.inf)
    upper = np.full(n_channels, np.inf)
    if limits:
        limited = np.fromiter(limits, dtype=np.int64)
        ranges = np.array(list(limits.values()), dtype=float).reshape(-1, 2)
        lower[limited], upper[limited] = ranges[:, 0], ranges[:, 1]
    return lower, upper


def _limit_arrays(skeleton: Skeleton, columns: np.ndarray, limits) -> tuple[np.ndarray, np.ndarray]:
    """Solver-unit bounds (n,) for the unknown `columns` (radians for rotations, ±inf: none)."""
    lower, upper = channel_limits(skeleton.n_channels, limits)
    rot = skeleton.channel_is_rotation[columns]
    return (
        np.where(rot, np.radians(lower[columns]), lower[columns]),
        np.where(rot, np.radians(upper[columns]), upper[columns]),
    )


_POSES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_POSES_LOCK = threading.Lock()


def _same_array(a, b) -> bool:
    return (a is None) == (b is None) and (a is None or np.array_equal(a, b))


def goal_values_only(a: BoundSet, b: BoundSet) -> bool:
    """True where `b` differs from `a` at most in its goals' values (targets and offsets): the
    same constraints, effectors, offsets, priorities, rows, recruited joints, goal kinds, frames
    and timings, limits and preservation. Then the problem's layout, its active frames and its
    goal weights are the same, and only goal points change (`Problem.retarget`)."""
    if a is b:
        return True
    if (
        a.preserve_joint_angles != b.preserve_joint_angles
        or a.set_to_clip != b.set_to_clip
        or dict(a.limits) != dict(b.limits)
        or len(a.constraints) != len(b.constraints)
    ):
        return False
    for ca, cb in zip(a.constraints, b.constraints, strict=True):
        if (
            ca.priority != cb.priority
            or ca.effector != cb.effector
            or not np.array_equal(ca.offset, cb.offset)
            or tuple(ca.recruit_joints) != tuple(cb.recruit_joints)
            or not np.array_equal(ca.rows, cb.rows)
            or ca.hold_when_inactive != cb.hold_when_inactive
            or len(ca.goals) != len(cb.goals)
            or ca.task != cb.task
            or not _same_array(ca.aim_axis, cb.aim_axis)
            or tuple(ca.com_joints) != tuple(cb.com_joints)
            or not _same_array(ca.com_points, cb.com_points)
            or not _same_array(ca.com_weights, cb.com_weights)
        ):
            return False
        for ga, gb in zip(ca.goals, cb.goals, strict=True):
            if ga.kind != gb.kind or ga.frame != gb.frame or tuple(ga.timing) != tuple(gb.timing):
                return False
    return True


def original_pose(
    clip: Clip, frames: np.ndarray | None = None, joints: set[int] | None = None
) -> Pose:
    """FK of every frame of `clip` (or of `frames` (k,) only), the whole clip's computed once
    per clip (clips are immutable): the editor prepares a new problem on every move of a drag,
    for the same clip; it is read-only, as every problem of the clip shares it. Frames asked for
    are taken from that pose where it exists (a read-only view of it where they are consecutive,
    else a copy), else computed alone (not kept), and then of `joints` and their chains only
    where given (the others NaN).
    Compiled (`compiled_pose`): a joint's pose is the same whichever other joints and frames
    are computed with it."""
    with _POSES_LOCK:
        pose = _POSES.get(clip)
    if frames is not None:
        if pose is None:
            return compiled_pose(clip.skeleton, clip.channels[frames], joints)
        frames = np.asarray(frames)
        if (
            frames.dtype.kind in "iu"
            and frames.size
            and frames[0] >= 0
            and (np.diff(frames) == 1).all()
        ):  # consecutive: a read-only view
            at = slice(int(frames[0]), int(frames[-1]) + 1)
            return Pose(readonly(pose.R_world[at]), readonly(pose.p_world[at]))
        return Pose(pose.R_world[frames], pose.p_world[frames])
    if pose is None:
        pose = compiled_pose(clip.skeleton, clip.channels)
        readonly(pose.R_world), readonly(pose.p_world)  # shared: by every problem of the clip
        with _POSES_LOCK:
            _POSES[clip] = pose
    return pose


def compiled_pose(skeleton: Skeleton, channels: np.ndarray, joints: set[int] | None = None) -> Pose:
    """`solver.kinematics.forward_kinematics` by the compiled kernels.pose_frames (the same
    transforms to rounding, a few times faster): of `joints` and their chains only where given,
    the other joints NaN."""
    J = skeleton.n_joints
    wanted = np.ones(J, dtype=bool) if joints is None else chains_mask(skeleton, joints)
    rot_col, rot_axis = (np.array(a) for a in skeleton.rotation_slots)  # -1 / 0: fewer
    channels = np.ascontiguousarray(channels, dtype=float)
    F = channels.shape[0]
    fill = np.empty if joints is None else lambda shape: np.full(shape, np.nan)
    R, p = fill((F, J, 3, 3)), fill((F, J, 3))
    kn.pose_frames(
        channels,
        np.ascontiguousarray(skeleton.parents, dtype=np.int64),
        np.ascontiguousarray(skeleton.offsets, dtype=float),
        rot_col,
        rot_axis,
        np.ascontiguousarray(skeleton.position_columns, dtype=np.int64),
        wanted,
        R,
        p,
    )
    return Pose(R, p)


def track_joints(bound: BoundSet) -> set[int]:
    """The joints whose original pose the goal tracks read: effectors, goal frames and the
    centre of mass's segment joints (their chains are what FK must compute for them)."""
    joints = {int(c.effector) for c in bound.constraints}
    joints |= {int(g.frame) for c in bound.constraints for g in c.goals if g.frame >= 0}
    joints |= {int(j) for c in bound.constraints for j in c.com_joints}
    return joints


def active_frames(bound: BoundSet, times: np.ndarray) -> np.ndarray:
    """(F,) bool: frames at `times` (F,) where some goal of some constraint is active (the
    frames a solve changes; GoalTrack.goal_active, from the timings alone)."""
    active = np.zeros(len(times), dtype=bool)
    for c in bound.constraints:
        for g, span in zip(c.goals, activity_spans(times, c.goals), strict=True):
            active[span] |= activity(times[span], g.timing) > 0  # inactive outside its span
    return active


def build_problem(clip: Clip, bound: BoundSet, settings: SolverSettings | None = None) -> Problem:
    """The kernel arrays of `bound` on the active frames of `clip` (the ORIGINAL motion: the
    goals' original trajectories and the preservation target)."""
    st = settings or SolverSettings()
    sk = clip.skeleton
    F, K = clip.n_frames, len(bound.constraints)
    # Everything on the active frames only (one row each): the other frames are never solved.
    active = active_frames(bound, clip.times)
    idx = np.flatnonzero(active)
    A = idx.size
    row_of = np.full(F, -1, dtype=np.int64)
    row_of[idx] = np.arange(A)
    active_pose = original_pose(clip, idx, track_joints(bound))
    tracks = goal_tracks(bound, clip.times[idx], active_pose) if K else ()
    recruited = [recruited_columns(sk, c) for c in bound.constraints]
    columns = np.unique(np.concatenate(recruited)) if K else np.zeros(0, dtype=np.int64)
    needed = {c.effector for c in bound.constraints}
    needed |= {term.frame for t in tracks for term in t.terms if term.frame != WORLD}
    needed |= {t.frame for t in tracks if isinstance(t, OrientationTrack) and t.frame != WORLD}
    needed |= {int(j) for c in bound.constraints for j in c.com_joints}
    plan = FKPlan.build(sk, columns, needed, frozenset(int(c) for c in bound.limits))
    size = skeleton_size(sk)
    lower, upper = _limit_arrays(sk, plan.columns, bound.limits)
    # The original active frames as solver values (A, V) and unknowns (A, n). Every array the
    # kernels read is C-ordered (a column selection is not): the types warm_up compiles.
    base_values = solver_values(sk, clamp_limits(clip.channels[idx], bound.limits))
    theta0 = np.ascontiguousarray(np.clip(base_values[:, plan.columns], lower, upper))
    theta0[:, plan.dof_slot >= 6] = 0.0  # a free row's unknowns: its increment
    rot = sk.channel_is_rotation[plan.columns]
    vs = np.where(rot, 1.0, st.translation_scale * size)
    step_scale = np.where(rot, 1.0, size) / vs

    # Tasks stacked level by level (highest first), each level's tasks in set order.
    priorities = sorted({c.priority for c in bound.constraints})
    order = sorted(range(K), key=lambda k: (priorities.index(bound.constraints[k].priority), k))
    task_m = np.array(
        [np.asarray(c.rows).reshape(-1, 3).shape[0] for c in bound.constraints], dtype=np.int64
    ).reshape(K)
    row_start = np.zeros(K, dtype=np.int64)
    level_start = np.zeros(len(priorities) + 1, dtype=np.int64)
    at = 0
    for k in order:
        row_start[k] = at
        at += int(task_m[k])
        level_start[priorities.index(bound.constraints[k].priority) + 1] = at
    for lv in range(1, len(level_start)):
        level_start[lv] = max(level_start[lv], level_start[lv - 1])
    task_level = np.array(
        [priorities.index(c.priority) for c in bound.constraints], dtype=np.int64
    ).reshape(K)
    level_recruit = np.zeros((len(priorities), plan.columns.size), dtype=bool)
    rows = np.zeros((K, 3, 3))
    recruits = np.zeros(sk.n_channels, dtype=bool)
    for k, c in enumerate(bound.constraints):
        recruits[:] = False
        recruits[recruited[k]] = True
        level_recruit[task_level[k]] |= recruits[plan.columns]
        # An aim's rows are its local basis b1, b2, a (the kernels build its 2 rows from it).
        r = aim_basis(c.aim_axis) if c.task == "aim" else np.asarray(c.rows, float).reshape(-1, 3)
        rows[k, : r.shape[0]] = r
    term_start = np.zeros(K + 1, dtype=np.int64)
    term_row, weights, points = [], [], []
    for k, t in enumerate(tracks):
        for term in t.terms:
            term_row.append(-1 if term.frame == WORLD else plan.row(term.frame))
            weights.append(term.weight)
            points.append(term.local_point)
        term_start[k + 1] = len(term_row)
    # Per active frame: (A, T), (A, T, 3), (A, K).
    term_weight = np.stack(weights, axis=1) if weights else np.zeros((A, 0))
    term_point = np.stack(points, axis=1) if points else np.zeros((A, 0, 3))
    if K:
        constrained = np.stack([t.constrained for t in tracks], axis=1)
    else:
        constrained = np.zeros((A, 0), dtype=bool)
    task_args = (
        np.array([plan.row(c.effector) for c in bound.constraints], dtype=np.int64).reshape(K),
        np.array([c.offset for c in bound.constraints], dtype=float).reshape(K, 3),
        rows,
        task_m,
        row_start,
        task_level,
        level_start,
        level_recruit,
        term_start,
        np.array(term_row, dtype=np.int64),
        term_weight,
        term_point,
        constrained,
        *_kind_arrays(bound, tracks, plan, A, st.angle_length * size),
    )
    # The unknowns' limits (radians / clip units, ±inf: none) and scales (see the module
    # docstring): the kernels' `bounds` tuple.
    bounds = (lower, upper, np.isfinite(lower) | np.isfinite(upper), vs, step_scale)
    st_vector = settings_vector(st, size, bound.preserve_joint_angles)
    return Problem(
        clip,
        bound,
        st,
        size,
        plan,
        active,
        idx,
        row_of,
        base_values,
        theta0,
        bounds,
        task_args,
        st_vector,
        active_pose,
    )  # in field order


_KIND = {"point": kn.KIND_POINT, "orientation": kn.KIND_ORIENTATION, "aim": kn.KIND_AIM}
_KIND["com"] = kn.KIND_COM


def aim_basis(axis: np.ndarray) -> np.ndarray:
    """(3, 3) rows b1, b2, a: the unit aim axis a (3,) and two unit axes orthogonal to it (the
    coordinate axis least aligned with a, made orthogonal, then a × b1), in the same frame."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    ref = np.zeros(3)
    ref[int(np.argmin(np.abs(a)))] = 1.0
    b1 = ref - a * (a @ ref)
    b1 /= np.linalg.norm(b1)
    return np.array([b1, np.cross(a, b1), a])


def _kind_arrays(bound: BoundSet, tracks, plan: FKPlan, A: int, angle_length: float):
    """The tasks tuple's entries after `constrained` (solver.ik.kernels): task_kind, task_scale,
    eff_start, eff_row, eff_point, eff_weight, rot_frame, kind_slot, rot_target, aim_d0 (the
    last two with one row per active frame, `tracks` being on the A active frames)."""
    K = len(bound.constraints)
    kind = np.array([_KIND[c.task] for c in bound.constraints], dtype=np.int64).reshape(K)
    angle = (kind == kn.KIND_ORIENTATION) | (kind == kn.KIND_AIM)
    scale = np.where(angle, angle_length, 1.0).astype(float)
    eff_start = np.zeros(K + 1, dtype=np.int64)
    eff_row: list[int] = []
    eff_point: list[np.ndarray] = []
    eff_weight: list[float] = []
    rot_frame = np.full(K, -1, dtype=np.int64)
    kind_slot = np.full(K, -1, dtype=np.int64)
    n_rot = sum(c.task == "orientation" for c in bound.constraints)
    n_aim = sum(c.task == "aim" for c in bound.constraints)
    rot_target = np.zeros((A, max(1, n_rot), 3, 3))
    rot_target[:] = np.eye(3)
    aim_d0 = np.zeros((A, max(1, n_aim), 3))
    aim_d0[:, :, 0] = 1.0
    n_r = n_a = 0
    for k, (c, t) in enumerate(zip(bound.constraints, tracks, strict=True)):
        if c.task == "com":
            for j, pt, w in zip(c.com_joints, c.com_points, c.com_weights, strict=True):
                eff_row.append(plan.row(int(j)))
                eff_point.append(np.asarray(pt, dtype=float))
                eff_weight.append(float(w))
        elif c.task == "point":
            eff_row.append(plan.row(c.effector))
            eff_point.append(np.asarray(c.offset, dtype=float))
            eff_weight.append(1.0)
        elif isinstance(t, OrientationTrack):
            rot_frame[k] = -1 if t.frame == WORLD else plan.row(t.frame)
            kind_slot[k] = n_r
            rot_target[:, n_r] = t.target
            n_r += 1
        elif isinstance(t, AimTrack):
            kind_slot[k] = n_a
            aim_d0[:, n_a] = t.d0
            n_a += 1
        eff_start[k + 1] = len(eff_row)
    return (
        kind,
        scale,
        eff_start,
        np.array(eff_row, dtype=np.int64),
        np.array(eff_point, dtype=float).reshape(-1, 3),
        np.array(eff_weight, dtype=float),
        rot_frame,
        kind_slot,
        rot_target,
        aim_d0,
    )


def directionless_aims(problem: Problem, frames: np.ndarray, channels: np.ndarray) -> np.ndarray:
    """(k, K) bool: aim constraints with no direction on `frames` (k,) in the pose `channels`
    (k, C): a goal with weight closer to the effector point than the kernels' distance
    (kernels.AIM_MIN_DISTANCE x the task's scale: 1e-6 of the size, constraint-set-v2.md), where
    they leave that frame's aim unconstrained; the report says null."""
    K = len(problem.bound.constraints)
    out = np.zeros((frames.size, K), dtype=bool)
    aims = [k for k, c in enumerate(problem.bound.constraints) if c.task == "aim"]
    if not aims or frames.size == 0:
        return out
    term_start, term_row = problem.task_args[8], problem.task_args[9]
    joints = problem.plan.joints
    rows = {int(term_row[t]) for k in aims for t in range(term_start[k], term_start[k + 1])}
    needed = {problem.bound.constraints[k].effector for k in aims}
    needed |= {int(joints[r]) for r in rows if r >= 0}  # the aims' chains only
    pose = forward_kinematics(problem.clip.skeleton, channels, needed)
    term_weight, term_point = problem.task_args[10], problem.task_args[11]
    at = problem.rows(frames)
    for k in aims:
        c = problem.bound.constraints[k]
        x = point_in_joint(pose, c.effector, c.offset)
        for t in range(int(term_start[k]), int(term_start[k + 1])):
            local = term_point[at, t]
            r = int(term_row[t])
            y = local if r < 0 else point_in_joint(pose, int(joints[r]), local)
            near = np.linalg.norm(y - x, axis=1) < kn.AIM_MIN_DISTANCE * problem.task_args[14][k]
            out[:, k] |= near & (term_weight[at, t] > 0)
    return out


def free_rotations(plan: FKPlan, values: np.ndarray) -> np.ndarray:
    """(M, 3, 3) the local rotations of the free rows from their channels in `values` (V,)
    (identity on the other rows)."""
    R_free = np.broadcast_to(np.eye(3), (plan.joints.size, 3, 3)).copy()
    for r in np.flatnonzero(plan.free_rot):
        kn.channel_rotation(values, plan.rot_col[r], plan.rot_axis[r], R_free[r])
    return R_free


def frame_kinematics(
    plan: FKPlan, values: np.ndarray, R_free: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """The kernels' FK of one frame's solver values (V,), the free rows turned to `R_free`
    (M, 3, 3) (default: their channels): world rotations R (M, 3, 3) and origins p (M, 3) of
    `plan.joints`, and each unknown's world axis and pivot (n, 3) (for tests and tools; the
    solver calls the kernels directly)."""
    values = np.asarray(values, dtype=float)
    R_free = free_rotations(plan, values) if R_free is None else R_free
    M, n = plan.joints.size, plan.columns.size
    R, p = np.empty((M, 3, 3)), np.empty((M, 3))
    R_par, ax_local = np.empty((M, 3, 3)), np.empty((M, 3, 3))
    axis, pivot = np.empty((n, 3)), np.empty((n, 3))
    kn.forward(values, plan.fk_args(), plan.free_rot, R_free, R, p, R_par, ax_local)
    kn.unknown_axes(plan.dof_row, plan.dof_slot, R, p, R_par, ax_local, axis, pivot)
    return R, p, axis, pivot


def task_error_jacobian(
    problem: Problem, frame: int, values: np.ndarray, R_free: np.ndarray | None = None
) -> tuple[np.ndarray, ...]:
    """Every task's stacked error e (m_total,) and Jacobian J (m_total, n) (of rows @ (x - g),
    unscaled unknowns) on `frame` with the solver values `values` (V,) and free rows at
    `R_free` (see `frame_kinematics`) (for tests and tools)."""
    plan = problem.plan
    R, p, axis, pivot = frame_kinematics(plan, values, R_free)
    m_total = int(problem.task_args[6][-1])
    e, J = np.empty(m_total), np.empty((m_total, plan.columns.size))
    row = problem.row(frame)
    kn.task_rows(row, R, p, axis, pivot, plan.moves, plan.dof_slot, problem.task_args, e, J)
    return e, J
