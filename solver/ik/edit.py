"""Apply a bound constraint set to a clip: `edit_clip`, and `prepare_edit` to solve many times.

A frame is solved only if some constraint has an active goal on it; every other frame comes out
bit-identical to the input. The solved frames fall into runs of consecutive active frames, and
each run is solved in frame order by continuation: its first frame starts from the original
pose, every later frame from the original pose plus what the edit added to the frame before
(solver.ik.kernels.solve_span). The iterate then follows one IK branch along the run and halts
close to the same point on neighbouring frames: no branch flip, no jitter between frames, and
a few iterations per frame instead of tens. Each run of two frames or more is solved at least
twice: the first pass pulls preservation towards the original pose, the final pass towards the
original plus the first pass's edit low-passed along time (`smoothing_seconds`), so that where
the nearest optimum of the redundant joints switches between frames the motion follows the
smoothed edit (docs/solver.md); on a run where a constraint starts or stops acting, passes
between (`switch_passes`) each preserve the pass before's low-passed edit, the final pass the
last one's. A run of one frame, with nothing to low-pass along, is solved once.

The result is a pure function of (clip, set, settings): the runs come from the clip and the set
alone, a run is always solved from its first frame, and runs are independent of each other, so
the result does not depend on the threads, on the order runs are solved in, or on which frames
were asked for (a re-solve of some frames solves their runs from the start and returns what a
whole-clip solve gives there). Runs, and the passes of a run, are solved on threads (the
kernels release the GIL); a pass goes in pieces of at most `chunk` frames so that progress and
cancel are seen between pieces, carrying its exact state from piece to piece.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import gaussian_filter1d

from solver.clip import Clip
from solver.errors import SolveCancelledError
from solver.readonly import readonly
from solver.sets.model import BoundSet

from . import kernels
from .pops import original_steps, pop_excess
from .problem import (
    Problem,
    SolverSettings,
    build_problem,
    directionless_aims,
    recruited_columns,
)
from .smoothness import ROTATION_BOUND_DEG, rate_scale

_TRUNCATE = 4.0  # the smoothing Gaussian's reach, in σ


def _odd_extended(edit: np.ndarray, r: int, left: bool, right: bool) -> tuple[np.ndarray, int]:
    """`edit` (k, n) with, where `left` / `right`, r rows before / after it continued as its odd
    reflection about a zero row just outside it (the original frame next to a run, where the
    edit is 0), and that zero row; returns (the extended array, the row of edit[0] in it).
    With both, a run shorter than r continues antiperiodically (reflected about each zero row
    in turn), so that the reflections stay odd about both.

    A Gaussian low-pass of the extended edit goes through 0 on that frame: the low-passed edit
    leaves and joins the original with no step, where a zero padding leaves one of the edit's
    growth within σ of the edge (the final pass would start a plant that ramps in at a run's
    first frame away from the original pose)."""
    k, n = edit.shape
    if left and right:
        zero_ends = np.pad(edit, ((1, 1), (0, 0)))
        return np.pad(zero_ends, ((r, r), (0, 0)), mode="reflect", reflect_type="odd"), r + 1
    m = min(r, k)
    parts, start = [edit], 0
    if left:
        before = np.zeros((r + 1, n))
        before[r - m : r] = -edit[:m][::-1]
        parts.insert(0, before)
        start = r + 1
    if right:
        after = np.zeros((r + 1, n))
        after[1 : m + 1] = -edit[::-1][:m]
        parts.append(after)
    return (np.concatenate(parts) if len(parts) > 1 else edit), start


def _fade_out(frames: np.ndarray, t: int, length: int) -> np.ndarray:
    """(k,) from 1 at frame t to 0 at t + length and after (smoothstep: no kink at either end);
    1 before t; 0 from t on where length is 0 or less."""
    if length <= 0:
        return np.where(frames < t, 1.0, 0.0)
    x = np.clip((frames - t) / length, 0.0, 1.0)
    return 1.0 - x * x * (3.0 - 2.0 * x)


# The final pass of a run solves a piece once the first pass has solved it plus the smoothing
# radius, so it follows the first pass by a first-pass piece. The first pass goes in pieces of
# at most _FIRST_PASS_PIECE frames (its first piece _LEAD_FRAMES plus the radius), and the final
# pass takes whatever the first pass has made available (at most `chunk`): on a single long run
# the second thread starts after a few dozen frames and ends a first-pass piece after the first
# (on jump 15 ms, a whole chunk's 30 ms before; smaller first-pass pieces cost more in calls).
_LEAD_FRAMES = 32
_FIRST_PASS_PIECE = 64


def _pieces(s: int, e: int, chunk: int, first: int) -> list[tuple[int, int]]:
    """[a, b) pieces of the run [s, e): the first `first` frames long (at most `chunk`), the
    others `chunk`."""
    out, a = [], s
    b = min(e, s + max(1, min(chunk, first)))
    while a < e:
        out.append((a, b))
        a, b = b, min(e, b + chunk)
    return out


@dataclass(frozen=True, eq=False)
class EditResult:
    """`clip` the edited clip (same skeleton and format hints; unsolved frames bit-identical to
    the input); `errors` (F, K) per frame and constraint (BoundSet order), set units (degrees
    for orientation and aim constraints; NaN where an aim has no direction: its goal at the
    effector point), 0 where not constrained or not solved; `iterations`
    (F,) steps taken, 0 where not solved;
    `solved` (F,) bool frames that were solved; `solve_seconds` wall time of the call."""

    clip: Clip
    errors: np.ndarray
    iterations: np.ndarray
    solved: np.ndarray
    solve_seconds: float


def default_threads() -> int:
    """Worker threads by default: the CPUs this process may run on, at most 2."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        n = os.cpu_count() or 1
    return max(1, min(2, n))


def runs(active: np.ndarray) -> list[tuple[int, int]]:
    """Runs [start, stop) of consecutive True frames of `active` (F,) bool, in frame order."""
    a = np.concatenate([[False], np.asarray(active, dtype=bool), [False]])
    edges = np.flatnonzero(a[1:] != a[:-1])
    return [(int(s), int(e)) for s, e in zip(edges[::2], edges[1::2], strict=True)]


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


def prepare_edit(
    clip: Clip,
    bound: BoundSet,
    settings: SolverSettings | None = None,
    reuse: PreparedEdit | None = None,
) -> PreparedEdit:
    """The problem of applying `bound` to `clip`, built once (goal tracks on its active frames,
    the unknowns, the tasks as kernel arrays) and solved many times: `PreparedEdit.solve` for
    frames or the whole clip (what `edit_clip` does), `PreparedEdit.solve_frame` for one frame
    (the editor's drag). With `reuse`, a preparation for the same clip and settings whose set
    differs from `bound` in goal values only (a drag) is retargeted instead of built anew: the
    same result, for the cost of the changed goals' tracks (Problem.retarget)."""
    st = settings or SolverSettings()
    if reuse is not None and reuse.clip is clip and reuse.problem.settings == st:
        problem = reuse.problem.retarget(bound)
        if problem is not None:
            return PreparedEdit(problem)
    return PreparedEdit(build_problem(clip, bound, st))


class PreparedEdit:
    """See `prepare_edit`. Immutable once built; safe to solve from several threads."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.runs = runs(problem.active)

    @property
    def clip(self) -> Clip:
        return self.problem.clip

    @property
    def bound(self) -> BoundSet:
        return self.problem.bound

    def _span(
        self,
        frames: np.ndarray,
        carry: np.ndarray,
        lm: np.ndarray,
        hold: np.ndarray,
        target: np.ndarray,
        first_pass: bool = False,
        follow: float = 0.0,
        seen: np.ndarray | None = None,
        pull: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, ...]:
        """Solve `frames` (k,) (consecutive active frames, in order) by continuation from
        `carry` (n,) and the damping state `lm` (L,), both updated, with preservation pulling
        towards `target` (k, n); with the first pass's looser settings if `first_pass`;
        `carry` relative to the target with `follow` 1, to the original pose with 0
        (kernels.solve_span); `seen` (1,) the probe's state, carried from piece to piece of a
        pass like `carry` (default: a fresh one); `pull` (the pose (k, n) the levels are pulled
        towards, each level's weight (k, L)) in the final pass near the first pass's pops
        (`SolverSettings.pop_pull`; None: no pull)."""
        pb = self.problem
        k, K = frames.size, len(pb.bound.constraints)
        theta = np.empty((k, pb.n))
        err = np.empty((k, K))
        its = np.empty(k, dtype=np.int64)
        args = pb.kernel_args(first_pass)
        seen = np.zeros(1) if seen is None else seen
        if pull is None:
            pull = (target, np.zeros((k, pb.n_levels)))
        kernels.solve_span(
            pb.rows(frames), carry, lm, hold, seen, target, *pull, follow, *args, theta, err, its
        )
        return theta, err, its

    @cached_property
    def _pop_bound(self) -> float:
        """The smoothness rule's rotation bound at the clip's frame rate, radians."""
        rate = 1.0 / self.problem.clip.frame_time
        return float(np.radians(ROTATION_BOUND_DEG * rate_scale(rate)))

    @cached_property
    def _pop_joints(self) -> tuple[np.ndarray, np.ndarray]:
        """(moved, needed) (J,) bool: the joints whose rotation the edit may change, and those
        with their ancestors (whose original jerk the rule allows for)."""
        sk = self.problem.clip.skeleton
        columns = self.problem.plan.columns
        moved = np.zeros(sk.n_joints, dtype=np.bool_)
        moved[sk.channel_joint[columns[sk.channel_is_rotation[columns]]]] = True
        needed = moved.copy()
        for j in range(sk.n_joints - 1, -1, -1):
            if needed[j] and sk.parents[j] >= 0:
                needed[sk.parents[j]] = True
        return moved, needed

    @cached_property
    def _pop_rotation_unknowns(self) -> np.ndarray:
        """(n,) bool: the unknowns that are rotations (Euler channels or a free row's increment)."""
        slot = self.problem.plan.dof_slot
        return (slot < 3) | (slot >= 6)

    @property
    def smoothing_radius(self) -> int:
        """Frames on each side that the second pass's target of a frame reads (σ = smoothing
        seconds in frames, the Gaussian truncated at 4 σ as scipy does)."""
        sigma = self.problem.settings.smoothing_seconds / self.problem.clip.frame_time
        return int(_TRUNCATE * sigma + 0.5)

    def _smoothed_target(
        self, s: int, e: int, a: int, b: int, first: np.ndarray, mode: str = "constant"
    ) -> np.ndarray:
        """Preservation targets (b - a, n) of frames [a, b) of the run [s, e) for a pass after
        the first: the original unknowns plus the pass before's edit (first (e - s, n) - original)
        low-passed along time (Gaussian, σ = `smoothing_seconds`). Beyond an edge of the run
        next to an original frame the edit is its odd reflection about that frame
        (`_odd_extended`: the low-passed edit is 0 there, as the clip is), beyond the clip's
        own ends zero. Reads first[a - radius : b + radius] only (each output of the
        filter depends on its window alone), so any split of the run gives the same values.
        With `mode` "nearest" the edit beyond the run is its edge's instead of zero (what
        `SolverSettings.pop_pull` pulls towards: the run's edit, not its easing to the clip)."""
        pb = self.problem
        r = self.smoothing_radius
        lo, hi = max(s, a - r), min(e, b + r)
        theta0 = pb.theta0[pb.row(lo) : pb.row(lo) + hi - lo]  # a run's rows are consecutive
        sigma = pb.settings.smoothing_seconds / pb.clip.frame_time
        edit = first[lo - s : hi - s] - theta0
        at = 0
        if mode == "constant":  # beyond an edge next to an original frame: odd (_odd_extended)
            edit, at = _odd_extended(edit, r, lo == s > 0, hi == e < pb.clip.n_frames)
        delta = gaussian_filter1d(edit, sigma, axis=0, mode=mode, truncate=_TRUNCATE)
        return np.clip(theta0 + delta[at : at + hi - lo], pb.lower, pb.upper)[a - lo : b - lo]

    @cached_property
    def _switches(self) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
        """Where constraints stop or start acting within a run: (releases, engages), each
        {frame t: (n,) bool mask of unknowns}.

        A release at t: some constraint acts on frame t - 1 of the run and not on t (a goal
        ending with no ramp and nothing held after it, as a planted foot point's lift-off); its
        mask the switch unknowns of every constraint released at t. An engage at t: some
        constraint acts on t and not on t - 1 (a goal switching on, its target blended from the
        effector's original position); its mask the same, less the root's unknowns where a
        constraint also lets go at t: where one heel lands as the other lifts, the engage's and
        the release's offsets added up on the hips (the PyMO walk's at frame 814: 7.9° against
        5.7°). Elsewhere the root eases in too (PyMO 60 → 49 joint-frames beyond the rule, the
        pirouette 4 → 0, the hop 4 → 3, the arm switches 402 → 376).

        A constraint's switch unknowns: its recruited unknowns and those of every constraint
        of its level that shares a non-root one with it and acts on both frames of the switch.
        The heel and the toe of a foot pin its orientation together, through the ankle that
        only the toe recruits: where the heel lets go or lands while the toe stays planted, the
        ankle turns too (on the CMU hop, where a heel lands with its toe planted: 5.2° on the
        ankle in one frame with the heel's unknowns alone, 1.5° with the foot's). A constraint
        of another level gives way to it or it to that one, rather than pinning the pose with
        it: an elbow goal switching on at P3 under a P2 hand hold turned the forearm by 3.9° in
        a frame with the hand's unknowns taken in, 3.7° without (and a centre of mass recruiting
        the root would take in the whole body at every switch). One that switches on after it
        does not pin it either: an elbow goal and a hand goal at P3 switching on 8 frames apart,
        5.0° on the forearm with the hand's unknowns in the elbow's mask, 1.9° without."""
        pb = self.problem
        constrained = pb.task_args[12]  # (A, K) bool: the constraint acts on the frame
        sk = pb.clip.skeleton
        own = [np.isin(pb.plan.columns, recruited_columns(sk, c)) for c in pb.bound.constraints]
        not_root = ~np.isin(sk.channel_joint[pb.plan.columns], sk.roots)
        level = [c.priority for c in pb.bound.constraints]
        # partners[k]: the constraints of k's level sharing a non-root unknown with it
        K = len(own)
        partners = [
            [
                j
                for j in range(K)
                if j != k and level[j] == level[k] and (own[j] & own[k] & not_root).any()
            ]
            for k in range(K)
        ]

        def mask_of(k: int, staying: np.ndarray) -> np.ndarray:
            """k's switch unknowns, `staying` (K,) the constraints on across the switch."""
            m = own[k].copy()
            for j in partners[k]:
                if staying[j]:
                    m |= own[j]
            return m

        releases: dict[int, np.ndarray] = {}
        engages: dict[int, np.ndarray] = {}

        def add(out: dict, t: int, mask: np.ndarray) -> None:
            out[t] = out.get(t, np.zeros(pb.n, dtype=bool)) | mask

        for s, e in self.runs:
            rows = pb.rows(np.arange(s, e))
            before, after = constrained[rows[:-1]], constrained[rows[1:]]  # (e - s - 1, K)
            stay = before & after  # (e - s - 1, K): on across the step
            for i, k in zip(*np.nonzero(before & ~after), strict=True):
                add(releases, s + int(i) + 1, mask_of(k, stay[i]))
            for i, k in zip(*np.nonzero(~before & after), strict=True):
                t = s + int(i) + 1
                mask = mask_of(k, stay[i])
                if t in releases:  # one point lands as another lifts: the root is theirs
                    mask &= not_root
                add(engages, t, mask)
        return releases, engages

    def _switch_passes(self, s: int, e: int) -> int:
        """The passes between the first and the final one on the run [s, e): the settings'
        `switch_passes` where a constraint stops or starts acting inside it, else 0."""
        releases, engages = self._switches
        if any(s < t < e for t in (*releases, *engages)):
            return self.problem.settings.switch_passes
        return 0

    def _eased(
        self,
        s: int,
        e: int,
        target: np.ndarray,
        frames: np.ndarray,
        first: np.ndarray,
        fades: list,
        engages: dict[int, np.ndarray],
        fade_frames: int,
        aheads: dict[int, np.ndarray] | None = None,
    ) -> np.ndarray:
        """`target` (k, n) of `frames` (k,) of the run [s, e) plus the offsets below, clipped
        to the limits; each fades with a smoothstep over `fade_frames`, shortened to end by the
        frame after the run and to start at the run's first frame.

        - Each release's held offset, `fades` [(t, (n,))], from 1 at its frame t to 0.
        - Around each engage t (`_switches`), the offset at t of `first` (the pass before this
          one: its pose less its low-passed target there) on the engage's mask, from 0 to 1
          before t and back to 0 after: the pose moves towards the one the constraint will
          hold, and what the constraint leaves free does not snap back at t. Where the
          weights of engages on an unknown sum to more than 1, their weighted mean. Reads
          first[t + radius] at most. `aheads` keeps each engage's offset for the pass's later
          pieces (computed once per pass).
        """
        lo, hi = int(frames[0]), int(frames[-1]) + 1
        for t, held in fades:
            target = target + _fade_out(frames, t, min(fade_frames, e - t))[:, None] * held
        offset, weights = np.zeros_like(target), np.zeros_like(target)
        for t, mask in engages.items():
            if t - fade_frames >= hi or t + fade_frames <= lo:
                continue
            ahead = None if aheads is None else aheads.get(t)
            if ahead is None:
                ahead = first[t - s] - self._smoothed_target(s, e, t, t + 1, first)[0]
                if aheads is not None:
                    aheads[t] = ahead
            before = min(fade_frames, t - s)
            weight = (
                np.where(
                    frames < t,
                    _fade_out(t - frames, 0, before),
                    _fade_out(frames, t, min(fade_frames, e - t)),
                )[:, None]
                * mask
            )  # (k, n)
            offset += weight * ahead
            weights += weight
        # Engages closer than the fade on shared unknowns: their offsets' weighted mean, not
        # their sum (the pose's own offset counted twice); where the weights sum to 1 or less
        # (engages a fade or more apart) a plain sum.
        target = target + offset / np.maximum(1.0, weights)
        return np.clip(target, self.problem.lower, self.problem.upper)

    def _original_steps(self, s: int, e: int) -> tuple[np.ndarray, np.ndarray]:
        """The original's side of the smoothness rule on the run [s, e) (solver.ik.pops):
        w_t (J, e - s - 1, 3) and the chain jerk (J, e - s - 2); the run has 3 frames or more."""
        sk = self.problem.clip.skeleton
        m = e - s
        wo, chain = np.zeros((sk.n_joints, m - 1, 3)), np.zeros((sk.n_joints, m - 2))
        slot_cols, slot_axes = sk.rotation_slots
        channels = np.array(self.problem.clip.channels[s:e])  # writable C: warm_up's types
        original_steps(channels, slot_cols, slot_axes, sk.parents, self._pop_joints[1], wo, chain)
        return wo, chain

    def _pop_gate(
        self, s: int, e: int, a: int, b: int, first: np.ndarray, orig: list
    ) -> np.ndarray:
        """(b - a,) in [0, 1]: how far the pass before's edit `first` (e - s, n) of the run
        [s, e) breaks the smoothness rule near each frame of [a, b), beyond the bound and the
        original's own jerk (solver.ik.pops): 0 within it, 1 at twice the bound; the largest
        over the smoothing radius. `orig` the run's `_original_steps`, computed into the empty
        list on first need. Reads first[a - r - 1 : b + r + 1] only, and decides frame by
        frame, so any split of the run gives the same values."""
        pb = self.problem
        r = self.smoothing_radius
        lo, hi = max(s, a - r - 1), min(e, b + r + 1)
        out = np.zeros(b - a)
        if hi - lo < 3:
            return out
        # First the rotation unknowns' own second difference (a free row's unknowns are its
        # rotation increment in the parent's frame, close to what the rule measures): a frame
        # where it stays under half the bound keeps the rule, and needs no exact check.
        rows = pb.row(lo) + np.arange(hi - lo)
        rot = self._pop_rotation_unknowns
        added = first[lo - s : hi - s][:, rot] - pb.theta0[rows][:, rot]
        check = (np.abs(np.diff(added, n=2, axis=0)) > 0.5 * self._pop_bound).any(axis=1)
        if not check.any():
            return out
        if not orig:
            orig.extend(self._original_steps(s, e))
        wo, chain = orig
        sk = pb.clip.skeleton
        slot_cols, slot_axes = sk.rotation_slots
        excess = np.empty(hi - lo - 2)  # row t: frames lo + t .. lo + t + 2
        pop_excess(
            pb.channels(np.arange(lo, hi), first[lo - s : hi - s]),
            np.ascontiguousarray(wo[:, lo - s : hi - s - 1]),  # C order: warm_up's types
            np.ascontiguousarray(chain[:, lo - s : hi - s - 2]),
            slot_cols,
            slot_axes,
            self._pop_joints[0],
            self._pop_bound,
            excess,
        )
        per_frame = np.zeros(hi - lo + 2 * r)  # frame lo + i at r + i, padded by r each side
        per_frame[r + 1 : r + hi - lo - 1] = np.where(
            check, np.clip(excess / self._pop_bound, 0.0, 1.0), 0.0
        )
        spread = sliding_window_view(per_frame, 2 * r + 1).max(axis=1)  # (hi - lo,)
        return spread[a - lo : b - lo]

    def solve(
        self,
        frames: range | slice | np.ndarray | None = None,
        *,
        base: Clip | None = None,
        progress: Callable[[int, int], None] | None = None,
        cancel: Callable[[], bool] | None = None,
        threads: int | None = None,
        chunk: int = 256,
    ) -> EditResult:
        """Solve `frames` (a range, slice, index array or (F,) bool mask; default all).

        Frames outside `frames` are copied from `base` (default: the clip, the ORIGINAL motion
        the goals and preservation refer to). Each requested active frame gets the value of a
        whole-clip solve: every run holding one is solved whole. `progress(done, total)` is
        called with the run frames solved so far (in the calling thread; once with (0, 0) when
        nothing needs solving; with passes between, the run frames times the share of every
        pass after the first that is done); `cancel()` is checked between pieces of at most
        `chunk` frames, raising `SolveCancelledError`. `threads` solve runs and passes
        concurrently (default `default_threads()`).
        """
        t_start = time.perf_counter()
        pb = self.problem
        clip = pb.clip
        F, K = clip.n_frames, len(pb.bound.constraints)
        if chunk < 1:
            raise ValueError(f"chunk must be at least 1, got {chunk}")
        if threads is not None and threads < 1:
            raise ValueError(f"threads must be at least 1, got {threads}")
        src = clip if base is None else base
        if src.channels.shape != clip.channels.shape:
            raise ValueError(f"base has shape {src.channels.shape}, the clip {clip.channels.shape}")
        sel = _frame_indices(frames, F)
        wanted = np.zeros(F, dtype=bool)
        wanted[sel] = True
        out = np.array(src.channels, copy=True)
        if base is not None:
            out[sel] = clip.channels[sel]
        errors = np.zeros((F, K))
        iterations = np.zeros(F, dtype=np.int64)
        solved = np.zeros(F, dtype=bool)
        # Each run that holds a wanted active frame, solved whole (its smoothing pass reads
        # the whole run).
        spans = [(s, e) for s, e in self.runs if wanted[s:e].any()]
        total = sum(e - s for s, e in spans)

        def result() -> EditResult:
            seconds = time.perf_counter() - t_start
            # read-only and owned: the Clip keeps `out` without copying it
            return EditResult(
                clip.with_channels(readonly(out)), errors, iterations, solved, seconds
            )

        if total == 0:
            if progress is not None:
                progress(0, 0)
            return result()
        stop = threading.Event()
        results: queue.SimpleQueue = queue.SimpleQueue()

        smooth = pb.settings.smoothing_seconds > 0
        pulled = smooth and pb.settings.pop_pull > 0

        def two_passes(s: int, e: int) -> bool:
            """The run [s, e) is solved in two passes or more, each after the first preserving
            the pass before's low-passed edit (`_switch_passes`); a run of one frame has
            nothing to low-pass along, and its one pass preserves the original (as with
            smoothing_seconds 0)."""
            return smooth and e - s > 1

        if pulled:
            level_of = np.eye(pb.n_levels)[pb.task_args[5]]  # (K, L): each task's level, one-hot
        radius = self.smoothing_radius
        lead = _LEAD_FRAMES if total > chunk else chunk  # one piece a pass when not threaded

        def first_pass(s, e, first, first_w, done1: list, ready: threading.Condition):
            """The run [s, e)'s first pass (preservation towards the original), in pieces;
            `done1[0]` the frames done so far, announced on `ready`."""
            carry, lm, hold = np.zeros(pb.n), np.zeros(pb.n_levels), np.zeros(pb.n)
            seen = np.zeros(1)
            for a, b in _pieces(s, e, min(chunk, _FIRST_PASS_PIECE), lead + radius):
                if stop.is_set():
                    return
                fr = np.arange(a, b)
                theta, err, _ = self._span(
                    fr, carry, lm, hold, pb.theta0[pb.rows(fr)], True, seen=seen
                )
                first[a - s : a - s + fr.size] = theta
                if first_w is not None:  # each level's squared error
                    first_w[a - s : a - s + fr.size] = (err * err) @ level_of
                with ready:
                    done1[0] = a - s + fr.size
                    ready.notify_all()

        def final_pass(
            s, e, first, first_w, done1: list, ready: threading.Condition, into: tuple = ()
        ):
            """The run's final pass, in pieces of at most `chunk` frames, each as soon as the
            pass before (`first`, its progress `done1` announced on `ready`) has solved the
            frames its smoothed target reads, and as long as that allows (the passes of a run
            run side by side). With `into` (a buffer (e - s, n), its progress (1,) list and its
            Condition) a pass between the first and the final one (`switch_passes`), writing
            there; the first pass's pull weights `first_w` serve every pass."""
            carry, lm, hold = np.zeros(pb.n), np.zeros(pb.n_levels), np.zeros(pb.n)
            seen = np.zeros(1)
            smoothed = two_passes(s, e)  # its target: the pass before's low-passed edit

            reach = radius + 1 if first_w is not None else radius  # the pop gate reads one more

            def available() -> int:  # frames [s, available) whose smoothed target is known
                return e if done1[0] >= e - s else s + done1[0] - reach

            orig: list = []  # the original's side of the smoothness rule, once a gate needs it
            # Where a constraint stops acting, the pose it held eases into the target; around the
            # frame it starts, the pose eases towards the one it will hold (docs/solver.md).
            ease = pb.settings.switch_seconds if smoothed else 0.0
            lets_go, engages = ({}, {})
            if ease:
                releases, engaging = self._switches
                lets_go = {t: m for t, m in releases.items() if s < t < e}
                engages = {t: m for t, m in engaging.items() if s < t < e}
            fade_frames = max(1, round(ease / pb.clip.frame_time))
            if engages:  # the target before an engage reads the pass before at it
                reach += fade_frames
            fades: list = []  # (frame t it let go at, the offset held at t - 1 (n,))
            aheads: dict = {}  # each engage's offset, once computed (_eased)
            last = None  # the frame before the piece: (its pose, its target), both (n,)
            a = s
            while a < e:
                b = min(e, a + chunk)
                if smoothed:
                    with ready:
                        while available() <= a and not stop.is_set():
                            ready.wait(0.05)
                        b = min(b, available())
                b = min([b, *(t for t in lets_go if a < t < b)])  # a piece starts at a release
                if stop.is_set():
                    return
                fr = np.arange(a, b)
                follow = 0.0
                if smoothed:
                    target = self._smoothed_target(s, e, a, b, first)
                    # The carried edit follows the smoothed target (docs/solver.md).
                    follow = pb.settings.follow_target
                    if a == s:  # the run's first frame starts from the pass before's solution
                        theta0_s = pb.theta0[pb.row(s)]
                        carry = first[0] - theta0_s - follow * (target[0] - theta0_s)
                    if a in lets_go and last is not None:
                        held = np.where(lets_go[a], last[0] - last[1], 0.0)
                        fades.append((a, held))
                        # Now in the target (the base moves by follow x held): the start stays.
                        carry = carry - follow * held
                        hold[lets_go[a]] = 0.0  # the offset replaces the hold carried there
                    if fades or engages:
                        target = self._eased(
                            s, e, target, fr, first, fades, engages, fade_frames, aheads
                        )
                    fades = [(t, h) for t, h in fades if t + fade_frames > b]
                else:
                    target = pb.theta0[pb.rows(fr)]
                # Near the pass before's pops, the levels the first pass left unmet are pulled
                # towards its low-passed edit (SolverSettings.pop_pull, docs/solver.md).
                pull = None
                if first_w is not None and first_w[a - s : b - s].any():
                    weight = (
                        first_w[a - s : b - s] * self._pop_gate(s, e, a, b, first, orig)[:, None]
                    )
                    if weight.any():
                        pull = (self._smoothed_target(s, e, a, b, first, "nearest"), weight)
                # A pass between, like the first, only feeds the low-pass: its looser settings.
                span = self._span(
                    fr, carry, lm, hold, target, bool(into), follow=follow, seen=seen, pull=pull
                )
                last = (span[0][-1], target[-1])
                if into:
                    into[0][a - s : b - s] = span[0]
                    results.put((None, b - a))  # progress, queued before what depends on it
                    with into[2]:
                        into[1][0] = b - s
                        into[2].notify_all()
                else:
                    results.put((fr, *span))
                a = b

        tasks = []
        work_total = 0  # the frames of every pass after the first (progress)
        for s, e in spans:  # a run's passes are queued in order: each reads only earlier ones
            # The pull's weights, where a pop can be seen (a run of 3 frames or more)
            first_w = np.empty((e - s, pb.n_levels)) if pulled and e - s >= 3 else None

            before = _pass_buffer(e - s, pb.n)
            if two_passes(s, e):
                tasks.append((first_pass, s, e, before[0], first_w, *before[1:]))
                for _ in range(self._switch_passes(s, e)):
                    mid = _pass_buffer(e - s, pb.n)
                    tasks.append((final_pass, s, e, before[0], first_w, *before[1:], mid))
                    work_total += e - s
                    before = mid
            tasks.append((final_pass, s, e, before[0], first_w, *before[1:]))
            work_total += e - s
        done = work = 0

        def take(item) -> None:
            """A piece of a final pass (its frames, thetas, errors, iterations) into the
            result, or a pass between's progress (None, its frames)."""
            nonlocal done, work
            if item[0] is None:
                work += item[1]
            else:
                fr, theta, err, its = item
                out[fr] = pb.channels(fr, theta)
                errors[fr] = err / pb.error_unit
                iterations[fr] = its
                solved[fr] = True
                done += fr.size
                work += fr.size
            if progress is not None:  # in run frames: the share of the passes done
                progress(total * work // work_total, total)

        if total <= chunk:  # one piece per pass: in this thread (starting threads costs more)
            for task in tasks:
                if cancel is not None and cancel():
                    raise SolveCancelledError("solve cancelled")
                task[0](*task[1:])
                while not results.empty():
                    take(results.get())
            n_threads = 0
        else:
            n_threads = min(default_threads() if threads is None else threads, len(tasks))
        pool = ThreadPoolExecutor(n_threads) if n_threads else None
        try:
            futures = [pool.submit(*task) for task in tasks] if pool else []
            while done < total:
                if cancel is not None and cancel():
                    raise SolveCancelledError("solve cancelled")
                try:
                    take(results.get(timeout=0.05))
                except queue.Empty:
                    for fut in futures:
                        if fut.done() and fut.exception() is not None:
                            raise fut.exception() from None
        finally:
            stop.set()
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        # An aim with no direction on a frame (its goal at the effector point) has no error.
        idx = np.flatnonzero(solved)
        errors[idx] = np.where(directionless_aims(pb, idx, out[idx]), np.nan, errors[idx])
        # Frames of a run that were not asked for were solved only to solve the run.
        unwanted = solved & ~wanted
        out[unwanted] = src.channels[unwanted]
        errors[unwanted] = 0.0
        iterations[unwanted] = 0
        solved &= wanted
        return result()

    def solve_frame(
        self, frame: int, start: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One frame alone: (channels (C,) degrees / clip units, errors (K,) set units).

        `start` (C,) the pose to start from (e.g. the frame's current solution while a goal is
        dragged: the iteration then only follows the change); default its original pose. A
        preview: the clip's own solution of the frame is `solve`'s, which continues along the
        frame's run. An inactive frame is its original pose."""
        pb = self.problem
        f = int(frame)
        if not 0 <= f < pb.clip.n_frames:
            raise IndexError(f"frame {f} outside 0..{pb.clip.n_frames - 1}")
        K = len(pb.bound.constraints)
        if not pb.active[f]:
            return np.array(pb.clip.channels[f]), np.zeros(K)
        theta0 = pb.theta0[pb.row(f)]
        carry = np.zeros(pb.n)
        if start is not None:
            carry = pb.unknowns(f, start) - theta0
        fr = np.array([f])
        # Preservation holds the start's edit: the preview follows the change only.
        theta, err, _ = self._span(
            fr, carry, np.zeros(pb.n_levels), np.zeros(pb.n), (theta0 + carry)[None]
        )
        channels = pb.channels(fr, theta)
        err = np.where(directionless_aims(pb, fr, channels), np.nan, err / pb.error_unit)
        return channels[0], err[0]


def _pass_buffer(k: int, n: int) -> tuple[np.ndarray, list, threading.Condition]:
    """A pass's solution (k, n) of a run of k frames, its progress (the frames done, in a list
    of one) and the Condition that announces it."""
    return np.empty((k, n)), [0], threading.Condition()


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
    """Apply `bound` to `clip` and return the edited clip with per-frame errors: the same as
    `prepare_edit(clip, bound, settings).solve(frames, ...)` (see `PreparedEdit.solve`); the
    result does not depend on `threads` or `chunk`."""
    t_start = time.perf_counter()
    prepared = prepare_edit(clip, bound, settings)
    res = prepared.solve(
        frames, base=base, progress=progress, cancel=cancel, threads=threads, chunk=chunk
    )
    return EditResult(
        res.clip, res.errors, res.iterations, res.solved, time.perf_counter() - t_start
    )
