"""The editor's Qt-free model: one clip, one constraint set, its solution, the cursor and selection.

Views subscribe with `Document.subscribe(callback)`; the callback receives the event name:

- "clip"      a new clip (and with it a new set, solution and selection);
- "set"       the constraint set changed (edit, undo, load);
- "solution"  solved frames arrived (`edited_channels` / `errors` changed);
- "preview"   a pending frame shows a preview of its solution (`show_preview`);
- "frame"     the current frame moved;
- "selection" the selected joint, constraint or goal changed;
- "paths"     the clip or set file path changed (title, recent files).

Every change of the clip or the set bumps `revision`. A solution computed for an older revision
is refused by `apply_solution`, so no stale result ever reaches a view, whatever order worker
threads finish in. `pending` marks the frames whose solution is out of date; a change of the set
adds the frames it affects (`affected_frames`), an accepted solution clears the frames it solved.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from solver.clip import Clip
from solver.files.units import ClipUnits, clip_units
from solver.ik.edit import runs
from solver.ik.problem import compiled_pose, original_pose
from solver.kinematics import Pose
from solver.sets.binding import bind_constraint_set
from solver.sets.model import BoundSet, Constraint, ConstraintSet, Goal

Listener = Callable[[str], None]

# A goal's window is [t0, t3]; half a frame of slack keeps a frame that a float rounding puts
# just outside the window among the affected ones.
_WINDOW_SLACK = 0.5


@dataclass(frozen=True)
class Selection:
    """What the animator has selected: indices into the skeleton and the set (-1 = none)."""

    joint: int = -1
    constraint: int = -1
    goal: int = -1


class Document:
    """The open clip and constraint set with their solution; see the module docstring."""

    def __init__(self) -> None:
        self._listeners: list[Listener] = []
        self.clip: Clip | None = None
        self.clip_path: str | None = None
        # The clip's length unit and up axis: given for every clip (the command line's
        # --clip-units), or chosen for this clip (the status bar's menu, remembered per file).
        self.clip_units_override: str | None = None
        self.clip_units_choice: str | None = None
        self.clip_up_choice: str | None = None
        self.cset: ConstraintSet = ConstraintSet()
        self.set_path: str | None = None
        self.bound: BoundSet | None = None
        self.original_pose: Pose | None = None
        self.edited_channels: np.ndarray = np.zeros((0, 0))
        self.errors: np.ndarray = np.zeros((0, 0))
        self.pending: np.ndarray = np.zeros(0, dtype=bool)
        self.frame: int = 0
        self.selection = Selection()
        self.revision: int = 0

    # ------------------------------------------------------------------ observers
    def subscribe(self, callback: Listener) -> None:
        self._listeners.append(callback)

    def unsubscribe(self, callback: Listener) -> None:
        self._listeners.remove(callback)

    def _emit(self, event: str) -> None:
        for callback in list(self._listeners):
            callback(event)

    # ------------------------------------------------------------------ derived facts
    @property
    def has_clip(self) -> bool:
        return self.clip is not None

    @property
    def n_frames(self) -> int:
        return 0 if self.clip is None else self.clip.n_frames

    @property
    def frame_time(self) -> float:
        return 1.0 if self.clip is None else self.clip.frame_time

    @property
    def time(self) -> float:
        """Time of the current frame, seconds."""
        return self.frame * self.frame_time

    @property
    def set_to_clip(self) -> float:
        """Factor from the set's length unit to the clip's."""
        return 1.0 if self.bound is None else float(self.bound.set_to_clip)

    def edited_clip(self) -> Clip:
        """The clip with the current solution's channels (F, C)."""
        if self.clip is None:
            raise RuntimeError("no clip is open")
        return self.clip.with_channels(self.edited_channels)

    def edited_pose_at(self, frame: int) -> Pose:
        """World pose of one frame of the edited motion (a 1-frame `Pose`; compiled FK: the view
        asks for it on every move of a drag)."""
        if self.clip is None:
            raise RuntimeError("no clip is open")
        return compiled_pose(self.clip.skeleton, self.edited_channels[frame : frame + 1])

    def original_pose_at(self, frame: int) -> Pose:
        if self.original_pose is None:
            raise RuntimeError("no clip is open")
        return Pose(
            self.original_pose.R_world[frame : frame + 1],
            self.original_pose.p_world[frame : frame + 1],
        )

    def constraint(self, index: int | None = None) -> Constraint | None:
        """The constraint at `index` (default: the selected one), or None."""
        index = self.selection.constraint if index is None else index
        if 0 <= index < len(self.cset.constraints):
            return self.cset.constraints[index]
        return None

    def goal(self) -> Goal | None:
        """The selected goal, or None."""
        c = self.constraint()
        if c is not None and 0 <= self.selection.goal < len(c.goals):
            return c.goals[self.selection.goal]
        return None

    @property
    def units_override(self) -> str | None:
        """The clip unit in force instead of the detected one (None: detect)."""
        return self.clip_units_choice or self.clip_units_override

    @property
    def up_override(self) -> str | None:
        """The up axis in force instead of the detected one (None: detect)."""
        return self.clip_up_choice

    def units(self) -> ClipUnits:
        """The open clip's unit and up axis, detected or overridden."""
        if self.clip is None:
            raise RuntimeError("no clip is open")
        return clip_units(self.clip, self.units_override, self.up_override)

    def bind(self, cset: ConstraintSet) -> BoundSet:
        """Bind `cset` to the open clip (raises ConstraintSetError when it does not fit)."""
        if self.clip is None:
            raise RuntimeError("no clip is open")
        return bind_constraint_set(
            cset,
            self.clip,
            clip_units=self.units_override,
            path=self.set_path,
            clip_up=self.up_override,
        )

    # ------------------------------------------------------------------ changes
    def load(
        self,
        clip: Clip,
        cset: ConstraintSet | None = None,
        *,
        clip_path: str | None = None,
        set_path: str | None = None,
        bound: BoundSet | None = None,
    ) -> None:
        """Replace the clip (and the set: `cset`, or an empty one). Everything is to be solved."""
        cset = ConstraintSet() if cset is None else cset
        self.clip = clip
        self.clip_path = clip_path
        self.set_path = set_path
        self.bound = self.bind(cset) if bound is None else bound
        self.cset = cset
        self.original_pose = original_pose(clip)  # shared with the solver's prepared problems
        self.edited_channels = np.array(clip.channels, dtype=float, copy=True)
        self.errors = np.zeros((clip.n_frames, len(cset.constraints)))
        self.pending = np.ones(clip.n_frames, dtype=bool)
        self.frame = 0
        self.selection = Selection(constraint=0 if cset.constraints else -1)
        self.revision += 1
        self._emit("clip")
        self._emit("paths")

    def replace_set(
        self,
        cset: ConstraintSet,
        *,
        selection: Selection | None = None,
        set_path: str | None = None,
        bound: BoundSet | None = None,
    ) -> np.ndarray:
        """Make `cset` the constraint set; returns the (F,) bool frames it affects.

        Binding happens first, so a set that does not fit the clip raises and changes nothing.
        """
        if self.clip is None:
            raise RuntimeError("no clip is open")
        bound = self.bind(cset) if bound is None else bound
        affected = affected_frames(self.cset, cset, self.clip.times)
        old = self.cset
        self.cset = cset
        self.bound = bound
        self.errors = _remap_errors(self.errors, old, cset)
        self.pending |= affected
        self.revision += 1
        wanted = self.selection if selection is None else selection
        old_selection = self.selection
        self.selection = _clamp_selection(wanted, cset, self.clip.skeleton.n_joints)
        if set_path is not None:
            self.set_path = set_path
        self._emit("set")
        if self.selection != old_selection:
            self._emit("selection")
        if set_path is not None:
            self._emit("paths")
        return affected

    def set_paths(self, *, clip_path: str | None = None, set_path: str | None = None) -> None:
        if clip_path is not None:
            self.clip_path = clip_path
        if set_path is not None:
            self.set_path = set_path
        self._emit("paths")

    def set_frame(self, frame: int) -> None:
        frame = int(np.clip(frame, 0, max(self.n_frames - 1, 0)))
        if frame != self.frame:
            self.frame = frame
            self._emit("frame")

    def select(
        self, *, joint: int | None = None, constraint: int | None = None, goal: int | None = None
    ) -> None:
        """Change the selection; arguments left None keep their value (a new constraint
        resets the goal unless one is given)."""
        s = self.selection
        if constraint is not None and constraint != s.constraint and goal is None:
            goal = -1
        new = Selection(
            joint=s.joint if joint is None else joint,
            constraint=s.constraint if constraint is None else constraint,
            goal=s.goal if goal is None else goal,
        )
        if self.clip is not None:
            new = _clamp_selection(new, self.cset, self.clip.skeleton.n_joints)
        if new != self.selection:
            self.selection = new
            self._emit("selection")

    def show_preview(self, frame: int, channels: np.ndarray) -> bool:
        """Show `channels` (C,) as pending frame `frame`'s pose: the solver's quick preview of
        it (the current frame during a goal drag or while an edit re-solves). The frame stays
        pending, so its real solution still replaces it; refused (False) for a frame that is
        not pending."""
        if self.clip is None or not 0 <= frame < self.n_frames or not self.pending[frame]:
            return False
        self.edited_channels[frame] = channels
        self._emit("preview")
        return True

    def apply_solution(
        self,
        revision: int,
        frames: Sequence[int] | np.ndarray,
        channels: np.ndarray,
        errors: np.ndarray,
    ) -> bool:
        """Take solved `frames` (N,) with their `channels` (N, C) and `errors` (N, K).

        Refused (returns False) when computed for another revision than the current one.
        """
        if revision != self.revision or self.clip is None:
            return False
        frames = np.asarray(frames, dtype=np.int64)
        if frames.size == 0:
            return True
        self.edited_channels[frames] = channels
        if errors.shape[1] == self.errors.shape[1]:
            self.errors[frames] = errors
        self.pending[frames] = False
        self._emit("solution")
        return True


# ---------------------------------------------------------------------- affected frames
def goal_window(goal: Goal, times: np.ndarray) -> np.ndarray:
    """(F,) bool: frames inside the goal's [t0, t3] (where its activity can be non-zero)."""
    dt = times[1] - times[0] if times.size > 1 else 1.0
    slack = _WINDOW_SLACK * dt
    return (times >= goal.timing[0] - slack) & (times <= goal.timing[3] + slack)


def active_frames(cset: ConstraintSet, times: np.ndarray) -> np.ndarray:
    """(F,) bool: frames where some goal of some constraint is active (the solved frames)."""
    out = np.zeros(times.shape, dtype=bool)
    for c in cset.constraints:
        for g in c.goals:
            out |= goal_window(g, times)
    return out


def _strip_goals(c: Constraint) -> Constraint:
    return replace(c, goals=())


def affected_frames(before: ConstraintSet, after: ConstraintSet, times: np.ndarray) -> np.ndarray:
    """(F,) bool: the frames whose solution can differ between two sets.

    A change confined to goals (value, timing, frame, kind; goals added or removed while the
    constraint keeps at least one) affects the union of those goals' windows, old and new,
    widened to the whole runs of active frames they touch (the solver's unit). Any
    other change (priority, recruit, limits, preservation, a constraint added or removed, ...)
    affects every frame where some goal is active, before or after.
    """
    global_change = (
        before.units != after.units
        or before.preserve_joint_angles != after.preserve_joint_angles
        or dict(before.joint_limits) != dict(after.joint_limits)
        or len(before.constraints) != len(after.constraints)
    )
    if not global_change:
        for cb, ca in zip(before.constraints, after.constraints, strict=True):
            # A constraint with no goal holds its trajectory everywhere: gaining or losing the
            # last goal changes it on every frame.
            if _strip_goals(cb) != _strip_goals(ca) or (not cb.goals) != (not ca.goals):
                global_change = True
                break
    if global_change:
        return active_frames(before, times) | active_frames(after, times)
    out = np.zeros(times.shape, dtype=bool)
    for cb, ca in zip(before.constraints, after.constraints, strict=True):
        for k in range(max(len(cb.goals), len(ca.goals))):
            gb = cb.goals[k] if k < len(cb.goals) else None
            ga = ca.goals[k] if k < len(ca.goals) else None
            if gb == ga:
                continue
            for g in (gb, ga):
                if g is not None:
                    out |= goal_window(g, times)
    # The solver solves runs of consecutive active frames as one unit (continuation carries a
    # change forward, the smoothing pass a little back): every run the change touches, before
    # or after, is affected whole.
    widened = out.copy()
    for active in (active_frames(before, times), active_frames(after, times)):
        for start, stop in runs(active):
            if out[start:stop].any():
                widened[start:stop] = True
    return widened


def _remap_errors(errors: np.ndarray, old: ConstraintSet, new: ConstraintSet) -> np.ndarray:
    """Carry error columns over to the new set's constraints, matched by name (zeros if new)."""
    out = np.zeros((errors.shape[0], len(new.constraints)))
    index = {c.name: k for k, c in enumerate(old.constraints)}
    for k, c in enumerate(new.constraints):
        j = index.get(c.name)
        if j is not None and j < errors.shape[1]:
            out[:, k] = errors[:, j]
    return out


def _clamp_selection(s: Selection, cset: ConstraintSet, n_joints: int) -> Selection:
    joint = s.joint if 0 <= s.joint < n_joints else -1
    constraint = s.constraint if 0 <= s.constraint < len(cset.constraints) else -1
    goal = -1
    if constraint >= 0 and 0 <= s.goal < len(cset.constraints[constraint].goals):
        goal = s.goal
    return Selection(joint, constraint, goal)
