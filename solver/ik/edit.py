"""Apply a bound constraint set to a clip: `edit_clip`.

Frames are solved independently (solver.ik.solve), in chunks of frames batched together. A frame is
solved only if some constraint has an active goal on it (`GoalTrack.goal_active`); every other
frame comes out bit-identical to the input (or to `base` outside the requested `frames`).

The unknowns are the clip's channel values of the recruited joints: their rotation channels,
and the root's position channels when a root is recruited (position channels of other joints
never move). Solving on each joint's own Euler channels, starting from the original values,
keeps the result in the joint's order and continuous with the original: nothing to re-extract
or unwrap. Joint limits hold on every solved frame; a limited channel whose ORIGINAL value is
outside its range is clamped into it on solved frames (before solving, so the solve sees it)
and left untouched on unsolved frames (which must reproduce the input).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from solver.clip import Clip
from solver.errors import SolveCancelledError
from solver.ik.jacobians import DofLayout, solver_channels
from solver.ik.solve import SolveOutput, SolverSettings, Task, skeleton_size, solve
from solver.kinematics import forward_kinematics
from solver.sets.goals import WORLD, GoalTerm, GoalTrack, goal_tracks
from solver.sets.model import BoundConstraint, BoundSet
from solver.skeleton import Skeleton


@dataclass(frozen=True, eq=False)
class EditResult:
    """`clip` the edited clip (same skeleton and format hints; unsolved frames bit-identical to
    the input); `errors` (F, K) per frame and constraint (BoundSet order), set units, 0 where
    not constrained or not solved; `iterations` (F,) steps taken, 0 where not solved;
    `solved` (F,) bool frames that were solved; `solve_seconds` wall time of the call."""

    clip: Clip
    errors: np.ndarray
    iterations: np.ndarray
    solved: np.ndarray
    solve_seconds: float


def default_threads() -> int:
    """Worker threads `edit_clip` uses by default: the CPUs this process may run on, at most 2
    (measured: a third thread gains nothing on the chunk sizes used, see docs/solver.md)."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        n = os.cpu_count() or 1
    return max(1, min(2, n))


class _Done:
    """A finished result with the `Future.result()` interface (the serial path)."""

    def __init__(self, value) -> None:
        self._value = value

    def result(self):
        return self._value


def recruited_columns(skeleton: Skeleton, constraint: BoundConstraint) -> np.ndarray:
    """Clip columns a constraint may move: its recruited joints' rotation channels, plus the
    position channels of a recruited root."""
    cols: list[int] = []
    for j in constraint.recruit_joints:
        cols.extend(skeleton.rotation_columns[j])
        if skeleton.parents[j] < 0:
            cols.extend(int(c) for c in skeleton.position_columns[j] if c >= 0)
    return np.unique(np.array(cols, dtype=np.int64))


def chunk_count(total: int, chunk: int, threads: int) -> int:
    """Number of chunks for `total` frames: the fewest of at most `chunk` frames each whose
    count is a multiple of `threads`, so that, split as evenly as possible (sizes differ by at
    most one), every thread gets the same work (no thread idle while the last chunk runs).
    Never more chunks than frames."""
    n = -(-total // chunk)
    return min(-(-n // threads) * threads, total)  # no empty chunk


def _frame_indices(frames: range | slice | np.ndarray | None, n_frames: int) -> np.ndarray:
    if frames is None:
        return np.arange(n_frames)
    if isinstance(frames, slice):
        return np.arange(n_frames)[frames]
    idx = np.asarray(frames)
    if idx.dtype == bool:
        if idx.shape != (n_frames,):
            raise ValueError(f"a frame mask must have {n_frames} entries, got {idx.shape}")
        return np.flatnonzero(idx)
    idx = np.unique(idx.astype(np.int64).ravel())
    if idx.size and (idx[0] < 0 or idx[-1] >= n_frames):
        raise IndexError(f"frames outside 0..{n_frames - 1}: {idx[0]}..{idx[-1]}")
    return idx


def _limit_arrays(skeleton: Skeleton, columns: np.ndarray, limits) -> tuple[np.ndarray, np.ndarray]:
    """Solver-unit bounds (n,) for the unknown `columns` (radians for rotations, ±inf: none)."""
    lower = np.full(columns.size, -np.inf)
    upper = np.full(columns.size, np.inf)
    for i, c in enumerate(columns):
        if int(c) in limits:
            lo, hi = limits[int(c)]
            f = np.radians if skeleton.channel_is_rotation[c] else float
            lower[i], upper[i] = f(lo), f(hi)
    return lower, upper


def _clamp_limits(channels: np.ndarray, limits) -> np.ndarray:
    """(b, C) degrees with every limited column clamped into its range (a copy)."""
    out = np.array(channels, dtype=float)
    for c, (lo, hi) in limits.items():
        out[:, c] = np.clip(out[:, c], lo, hi)
    return out


def _tasks(
    bound: BoundSet,
    tracks: tuple[GoalTrack, ...],
    recruited: list[np.ndarray],
    layout: DofLayout,
) -> list[Task]:
    tasks = []
    for c, track, cols in zip(bound.constraints, tracks, recruited, strict=True):
        tasks.append(
            Task(
                effector=c.effector,
                offset=np.asarray(c.offset, dtype=float),
                rows=np.asarray(c.rows, dtype=float).reshape(-1, 3),
                priority=c.priority,
                recruited=np.isin(layout.columns, cols),
                constrained=track.constrained,
                terms=tuple(GoalTerm(t.frame, t.weight, t.local_point) for t in track.terms),
            )
        )
    return tasks


def prepare_edit(
    clip: Clip, bound: BoundSet, settings: SolverSettings | None = None
) -> PreparedEdit:
    """The problem of applying `bound` to `clip`, built once (goal tracks over the whole clip,
    the unknowns, the tasks) and solved many times: `PreparedEdit.solve` for frames or the whole
    clip (what `edit_clip` does), `PreparedEdit.solve_frame` for one frame (the editor's drag)."""
    return PreparedEdit(clip, bound, settings or SolverSettings())


class PreparedEdit:
    """See `prepare_edit`. Immutable once built; safe to solve from several threads."""

    def __init__(self, clip: Clip, bound: BoundSet, settings: SolverSettings) -> None:
        self.clip, self.bound, self.settings = clip, bound, settings

    def solve(
        self,
        frames: range | slice | np.ndarray | None = None,
        *,
        base: Clip | None = None,
        progress: Callable[[int, int], None] | None = None,
        cancel: Callable[[], bool] | None = None,
        threads: int | None = None,
    ) -> EditResult:
        """`edit_clip` on the prepared problem (same arguments, same result)."""
        return edit_clip(
            self.clip,
            self.bound,
            frames=frames,
            base=base,
            progress=progress,
            cancel=cancel,
            settings=self.settings,
            threads=threads,
        )

    def solve_frame(
        self, frame: int, start: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One frame: (channels (C,) degrees / clip units, errors (K,) set units).

        `start` (C,) the pose to start from (e.g. the frame's current solution while a goal is
        dragged: the iteration then only follows the change); default its original pose. A
        preview: the clip's own solution of the frame is `solve`'s (it depends on the frames
        before it in its run)."""
        res = self.solve(np.array([frame]), threads=1)
        return np.array(res.clip.channels[frame]), np.array(res.errors[frame])


def edit_clip(
    clip: Clip,
    bound: BoundSet,
    *,
    frames: range | slice | np.ndarray | None = None,
    base: Clip | None = None,
    progress: Callable[[int, int], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    chunk: int = 256,
    settings: SolverSettings | None = None,
    threads: int | None = None,
) -> EditResult:
    """Apply `bound` to `clip` and return the edited clip with per-frame errors.

    `frames` limits the solve to those frames (a range, slice, index array or (F,) bool mask);
    the others are copied from `base` (default: `clip`, which is always the ORIGINAL motion the
    goals and joint-angle preservation refer to). Frames are solved in chunks of at most
    `chunk`, as many as makes every thread's share equal (`chunk_count`), split evenly;
    `progress(done, total)` is called after each chunk with frames solved so far (called once
    with (0, 0) when nothing needs solving), and `cancel()` is checked before each chunk:
    when it returns True, `SolveCancelledError` is raised (after the chunks already running
    finish). `threads` worker threads solve chunks concurrently (default `default_threads()`;
    1: serial in the calling thread); the result does not depend on `threads` or `chunk`.
    """
    t_start = time.perf_counter()
    sk = clip.skeleton
    F, K = clip.n_frames, len(bound.constraints)
    if chunk < 1:
        raise ValueError(f"chunk must be at least 1, got {chunk}")
    if threads is not None and threads < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    src = clip if base is None else base
    if src.channels.shape != clip.channels.shape:
        raise ValueError(f"base has shape {src.channels.shape}, the clip {clip.channels.shape}")
    sel = _frame_indices(frames, F)
    out = np.array(src.channels, copy=True)
    out[sel] = clip.channels[sel]
    errors = np.zeros((F, K))
    iterations = np.zeros(F, dtype=np.int64)
    solved = np.zeros(F, dtype=bool)

    todo = np.zeros(0, dtype=np.int64)
    if K and sel.size:
        pose = forward_kinematics(sk, clip.channels[sel])
        tracks = goal_tracks(bound, clip.times[sel], pose)
        active = np.any([t.goal_active for t in tracks], axis=0)
        todo = np.flatnonzero(active)  # positions into sel
    total = int(todo.size)
    if total == 0:
        if progress is not None:
            progress(0, 0)
        return EditResult(
            clip.with_channels(out), errors, iterations, solved, time.perf_counter() - t_start
        )

    recruited = [recruited_columns(sk, c) for c in bound.constraints]
    columns = np.unique(np.concatenate(recruited))
    frames_needed = {c.effector for c in bound.constraints}
    frames_needed |= {term.frame for t in tracks for term in t.terms if term.frame != WORLD}
    layout = DofLayout.build(sk, columns, np.array(sorted(frames_needed)))
    lower, upper = _limit_arrays(sk, layout.columns, bound.limits)
    size = skeleton_size(sk)
    st = settings or SolverSettings()
    if layout.n == 0:  # nothing may move: report the errors of the original pose
        st = SolverSettings(**{**st.__dict__, "max_iterations": 0})
    rot = sk.channel_is_rotation[layout.columns]

    def solve_chunk(pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, SolveOutput]:
        """Solve the frames `pos` (positions into sel): (frame indices, channels, output)."""
        idx = sel[pos]
        sub = tuple(t.frames(pos) for t in tracks)
        original = _clamp_limits(clip.channels[idx], bound.limits)
        res = solve(
            layout,
            solver_channels(sk, original),
            _tasks(bound, sub, recruited, layout),
            size=size,
            preserve=bound.preserve_joint_angles,
            lower=lower,
            upper=upper,
            settings=st,
        )
        values = np.where(rot, np.degrees(res.values), res.values)
        start = np.where(rot, np.radians(original[:, layout.columns]), original[:, layout.columns])
        # Channels the solve left exactly where they started keep their exact original text.
        values = np.where(res.values == start, original[:, layout.columns], values)
        original[:, layout.columns] = values
        return idx, _clamp_limits(original, bound.limits), res

    # Chunks are independent (every frame starts from its original pose), so they may run on
    # worker threads (numpy releases the GIL in its large loops and LAPACK calls) with results
    # identical to a serial solve. At most `threads` chunks are in flight; `cancel` is checked
    # before each chunk is started and progress is reported in frame order.
    n_threads = min(default_threads() if threads is None else threads, -(-total // chunk))
    chunks = np.array_split(todo, chunk_count(total, chunk, n_threads))
    done = 0
    pool = ThreadPoolExecutor(n_threads) if n_threads > 1 else None
    try:
        pending: deque = deque()
        for i, pos in enumerate(chunks):
            if cancel is not None and cancel():
                raise SolveCancelledError("solve cancelled")
            if pool is None:
                pending.append(_Done(solve_chunk(pos)))
            else:
                pending.append(pool.submit(solve_chunk, pos))
            # Keep the pool busy; collect the oldest chunk once `n_threads` are in flight.
            while pending and (len(pending) >= n_threads or i == len(chunks) - 1):
                idx, channels, res = pending.popleft().result()
                out[idx] = channels
                errors[idx] = res.errors / bound.set_to_clip
                iterations[idx] = res.iterations
                solved[idx] = True
                done += idx.size
                if progress is not None:
                    progress(done, total)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return EditResult(
        clip.with_channels(out), errors, iterations, solved, time.perf_counter() - t_start
    )
