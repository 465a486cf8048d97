"""Iterative prioritized IK on a batch of independent frames.

Each frame starts from its original pose (the preservation target, clamped into the joint
limits): frames are then independent of each other and of the order they are solved in, so
re-solving a range of frames gives exactly what a whole-clip solve gives on them, and a frame
never inherits a failure of its neighbour. (Starting from the neighbouring solved frame would
save iterations but would make the result depend on the solve order and the chunking.)

One iteration, on the frames not yet finished:
1. FK and the unknowns' world axes (solver.ik.jacobians), every constraint's effector, instantaneous
   goal (re-evaluated in the edited pose: mobile frames follow the edit) and error
   ``e = rows @ (g - x)``;
2. halting, per frame: every constraint within `tolerance`; or the frame has stalled (no
   constraint's error changed by more than `variation_tolerance` since the previous iteration
   and the last preservation step was below `preservation_tolerance` radians) or hit
   `max_iterations`: it then polishes (below) before it finishes. Finished frames are no
   longer updated;
3. each error is clamped in length to `error_clamp` (the linearisation must hold; one factor
   per level, so clamping never changes the weighting of a level's compromise) and its
   Jacobian ``rows @ (J_effector - Σ_t w_t J_goal_point_t)`` (relative for mobile frames) built;
4. the strict-priority step (solver.ik.priority; each level's update and the preservation step
   are scaled down to at most `max_step` / `max_preservation_step` radians per unknown, which
   keeps a level's subspace and so the priorities) inside the joint-limit clamping loop
   (solver.ik.limits).

Polishing (up to `polish_iterations` more steps): no preservation, and a level pushes toward
its goal only while every level above it is met and it is not a conflicting level that has
stopped improving; the others hold still (error 0: they only compensate the steps above them).
The strict-priority step guarantees non-interference to first order only; a conflicting lower
level or the preservation task pushing every iteration leaves a second-order drift in the
higher levels, which these last steps remove. That is what makes a reachable level-1 constraint
meet 6e-5 of the figure's size whatever the lower levels ask.

Joint-angle preservation is the lowest level, ``Δθ += P_all · α (θ_orig - θ)`` (the form of
Baerlocher & Boulic, without a compensation term: the constraint steps keep their own
null-space parts and preservation pulls back a fraction of the way each iteration). α = 0.5:
with α = 1 the full null-space step toward the original angles, linear in the channels but
large, overshoots on the curved constraint manifold (e.g. the whole body pivoting about the line
through both held feet) and the iteration oscillates; α = 0.25 converges but twice as slowly.

Lengths in `SolverSettings` are fractions of the skeleton's size (`skeleton_size`), and the
priority step works on scaled unknowns (radians, and root translation in units of
`translation_scale` x size), so the solve does not depend on the clip's length unit: with raw
clip units a metre clip made root translation 20x cheaper than a CMU-unit clip, and the
whole-body pivot about the held feet oscillated (docs/solver.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from solver.files.units import rest_points
from solver.ik.jacobians import ChannelKinematics, DofLayout, evaluate, take
from solver.ik.limits import clamped_step
from solver.ik.priority import Level, PriorityParams, prioritized_step
from solver.sets.goals import WORLD, GoalTerm
from solver.skeleton import Skeleton

_EYE3 = np.eye(3)


def skeleton_size(skeleton: Skeleton) -> float:
    """Largest extent of the rest pose (offsets only, End Sites included), clip units: the
    length that tolerances and clamps are relative to (a standing figure's height)."""
    pts = rest_points(skeleton)
    extent = float((pts.max(axis=0) - pts.min(axis=0)).max())
    return extent if extent > 0 else 1.0


@dataclass(frozen=True)
class SolverSettings:
    """Iteration parameters; lengths are fractions of the skeleton size.

    `error_clamp` longest error a constraint may ask for in one iteration; `tolerance` error
    below which a constraint is met; `variation_tolerance` error change below which a frame has
    stopped progressing; `max_iterations` the cap; `rank_tolerance` relative rank threshold of
    projectors and inverses; `damping_epsilon` / `damping_max` ε and λ_max of the damping;
    `preservation_gain` α of joint-angle preservation (see the module docstring);
    `max_limit_loops` bound of the clamping loop; `max_step` / `max_preservation_step` largest
    change of one unknown (radians; root translation: fraction of the size) per level and
    iteration; `preservation_tolerance` preservation step (radians) below which preservation
    counts as converged; `polish_iterations` the final steps of a stalled frame;
    `translation_scale` the root translation (fraction of the size) that weighs like one radian
    in the joint-space metric (minimum-norm steps, damping, preservation).
    """

    max_iterations: int = 40
    error_clamp: float = 0.2
    tolerance: float = 1e-6
    variation_tolerance: float = 1e-4
    rank_tolerance: float = 1e-6
    damping_epsilon: float = 0.01
    damping_max: float = 0.04
    preservation_gain: float = 0.5
    max_limit_loops: int = 8
    max_step: float = 0.4
    max_preservation_step: float = 0.2
    preservation_tolerance: float = 1e-3
    polish_iterations: int = 6
    translation_scale: float = 0.02


@dataclass(frozen=True, eq=False)
class Task:
    """One constraint on B frames.

    `effector` joint, `offset` (3,) its point in the joint's frame; `rows` (m, 3) world
    directions constrained; `priority` (1 highest); `recruited` (n,) bool over the layout's
    unknowns; `constrained` (B,) bool frames where it has rows; `terms` its goal as weighted
    points fixed in frames (solver.sets.goals.GoalTerm with (B,) weights and (B, 3) local points).
    """

    effector: int
    offset: np.ndarray
    rows: np.ndarray
    priority: int
    recruited: np.ndarray
    constrained: np.ndarray
    terms: tuple[GoalTerm, ...]


@dataclass(frozen=True, eq=False)
class SolveOutput:
    """`values` (B, n) solved unknowns (radians / clip units), `errors` (B, K) per task at the
    returned pose, clip units, 0 where not constrained; `iterations` (B,) steps taken."""

    values: np.ndarray
    errors: np.ndarray
    iterations: np.ndarray


def _task_state(
    kin: ChannelKinematics, task: Task, idx: np.ndarray
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, np.ndarray, np.ndarray]]]:
    """Effector x (b, 3), error (b, m) and the (frame, weight, world point) of mobile terms."""
    x = kin.point(task.effector, task.offset)
    g = np.zeros_like(x)
    mobile = []
    for term in task.terms:
        w = term.weight[idx]
        if term.frame == WORLD:
            g += w[:, None] * term.local_point[idx]
        else:
            y = kin.point(term.frame, term.local_point[idx])
            g += w[:, None] * y
            mobile.append((term.frame, w, y))
    e = (g - x) @ task.rows.T
    return x, e * task.constrained[idx][:, None], mobile


def _task_jacobian(
    kin: ChannelKinematics, task: Task, x: np.ndarray, mobile, constrained: np.ndarray
) -> np.ndarray:
    """(b, m, n) relative Jacobian rows @ (J_x - Σ w J_goal_point), zero where not constrained."""
    J = kin.point_jacobian(task.effector, x)
    for frame, w, y in mobile:
        # Only the goal frame's own columns: elsewhere its Jacobian is zero.
        cols, Jg = kin.point_jacobian_columns(frame, y)
        if cols is None:
            J -= w[:, None, None] * Jg
        else:
            J[:, :, cols] -= w[:, None, None] * Jg
    if not (task.rows.shape == (3, 3) and np.array_equal(task.rows, _EYE3)):  # I: a point goal
        J = task.rows @ J
    if not constrained.all():
        J *= constrained[:, None, None]
    return J


def task_error_jacobian(kin: ChannelKinematics, task: Task) -> tuple[np.ndarray, np.ndarray]:
    """Error e (B, m) = rows @ (g - x) and its Jacobian (B, m, n) with respect to the unknowns,
    for `task` on all B frames of `kin` (the Jacobian of g - x is minus this: the solver steps
    along +J⁺ e). Zero rows where the task is not constrained."""
    idx = np.arange(kin.R.shape[0])
    x, e, mobile = _task_state(kin, task, idx)
    return e, _task_jacobian(kin, task, x, mobile, task.constrained)


def solve(
    layout: DofLayout,
    base: np.ndarray,
    tasks: Sequence[Task],
    *,
    size: float,
    preserve: bool,
    lower: np.ndarray,
    upper: np.ndarray,
    settings: SolverSettings | None = None,
) -> SolveOutput:
    """Solve B independent frames.

    `base` (B, C + 1) solver values of the original frames (solver.ik.jacobians.solver_channels);
    the unknowns start there (clamped into [lower, upper] (n,), ±inf where unlimited), and
    joint-angle preservation (if `preserve`) pulls them back there.
    """
    st = settings or SolverSettings()
    B, K = base.shape[0], len(tasks)
    if K == 0:
        raise ValueError("nothing to solve: no task")
    theta0 = np.clip(base[:, layout.columns], lower, upper)
    theta = theta0.copy()
    errors = np.zeros((B, K))
    iterations = np.zeros(B, dtype=np.int64)
    prev = np.full((B, K), np.inf)
    params = PriorityParams(
        rtol=st.rank_tolerance,
        atol=1e-12 * size,
        damping_epsilon=st.damping_epsilon * size,
        damping_max=st.damping_max * size,
        preservation_gain=st.preservation_gain,
        max_step=st.max_step,
        max_preservation_step=st.max_preservation_step,
    )
    priorities = sorted({t.priority for t in tasks})
    by_level = [[k for k, t in enumerate(tasks) if t.priority == p] for p in priorities]
    recruited = [np.any([tasks[k].recruited for k in ks], axis=0) for ks in by_level]
    act = np.arange(B)
    # The priority step works on scaled unknowns: radians, and root translation in units of
    # translation_scale x size, so its least-squares metric, damping and preservation do not
    # depend on the clip's length unit (see SolverSettings).
    vs = np.where(layout.dof_rotation, 1.0, st.translation_scale * size)
    step_scale = np.where(layout.dof_rotation, 1.0, size) / vs
    pres_size = np.zeros(B)  # last preservation step, max over unknowns (radians)
    polish = np.zeros(B, dtype=bool)
    polish_left = np.full(B, st.polish_iterations)
    last = st.max_iterations + st.polish_iterations
    for it in range(last + 1):
        values = base[act]
        values[:, layout.columns] = theta[act]
        kin = evaluate(layout, values)
        states = [_task_state(kin, t, act) for t in tasks]
        err = np.stack([np.linalg.norm(s[1], axis=1) for s in states], axis=1).reshape(-1, K)
        met = np.all(err <= st.tolerance * size, axis=1)
        steady = np.abs(err - prev[act]) <= st.variation_tolerance * size  # (b, K)
        stalled = np.all(steady, axis=1)
        stalled &= pres_size[act] <= st.preservation_tolerance
        stop = stalled | (it >= st.max_iterations)
        # A frame that stops progressing first polishes (up to polish_iterations more steps):
        # no preservation, and a level only pushes toward its goal while every level above it
        # is met and it is not a conflicting level that has stopped improving; the others just
        # hold still (error 0, compensating the steps above them). This removes the
        # second-order drift that lower levels and preservation leave in the higher ones.
        pol = polish[act]
        polish_left[act[pol]] -= 1
        fin = met | (pol & (stalled | (polish_left[act] < 0))) | (it == last)
        fin |= ~pol & stop & (st.polish_iterations == 0)
        polish[act[~pol & stop & ~fin]] = True
        errors[act[fin]] = err[fin]
        iterations[act[fin]] = it
        prev[act] = err
        go = np.flatnonzero(~fin)
        if go.size == 0:
            break
        act = act[go]
        if go.size < kin.R.shape[0]:
            kin = take(kin, go)
        # Jacobians in the scaled unknowns: only the position unknowns' constant part scales
        # (a rotation unknown's column is 1 in vs, a position unknown's rotation part is 0).
        kin = replace(kin, _D=kin._D * vs)
        J, e = [], []
        for t, (x, ek, mobile) in zip(tasks, states, strict=True):
            mob = [(f, w[go], y[go]) for f, w, y in mobile]
            J.append(_task_jacobian(kin, t, x[go], mob, t.constrained[act]))
            e.append(ek[go])
        # Error clamping, one factor per level: each constraint's error is at most error_clamp
        # long, and constraints sharing a level are scaled alike so that clamping never changes
        # the weighting of their least-squares compromise (its fixed point).
        limit = st.error_clamp * size
        polishing = polish[act]
        steady = steady[go]
        above_met = np.ones(act.size, dtype=bool)  # every level above this one is met
        for level, ks in enumerate(by_level):
            norms = np.stack([np.linalg.norm(e[k], axis=1) for k in ks], axis=1).max(axis=1)
            factor = np.minimum(1.0, limit / np.maximum(norms, 1e-300))
            # Polishing: push only below met levels, and (below the top level, which nothing
            # can be disturbed by) not a level that is unmet but no longer moving: a conflicting
            # level already as close as it gets.
            conflicting = (norms > st.tolerance * size) & np.all(steady[:, ks], axis=1)
            conflicting &= level > 0
            factor = np.where(~polishing | (above_met & ~conflicting), factor, 0.0)
            for k in ks:
                e[k] = e[k] * factor[:, None]
            above_met &= norms <= st.tolerance * size
        levels = [
            Level(np.concatenate([J[k] for k in ks], 1), np.concatenate([e[k] for k in ks], 1), r)
            for ks, r in zip(by_level, recruited, strict=True)
        ]
        th = theta[act]
        # Polishing frames get no preservation (a zero error: the same as an empty mask).
        pe = np.where(polish[act][:, None], 0.0, (theta0[act] - th) / vs) if preserve else None

        size_out = np.zeros(act.size)

        def step(rows, start, free, levels=levels, pe=pe, size_out=size_out):
            whole = rows.size == size_out.size  # the first pass: every frame, no copies
            sub = (
                levels if whole else [Level(lv.J[rows], lv.e[rows], lv.recruited) for lv in levels]
            )
            out = np.zeros(rows.size)
            d = prioritized_step(
                sub,
                params=params,
                preserve_error=pe if pe is None or whole else pe[rows],
                start=start / vs,
                free=free,
                step_scale=step_scale,
                preservation_size=out,
            )
            size_out[rows] = out
            return d * vs

        d = clamped_step(step, th, lower, upper, st.max_limit_loops)
        theta[act] = np.clip(th + d, lower, upper)
        pres_size[act] = size_out
    return SolveOutput(theta, errors, iterations)
