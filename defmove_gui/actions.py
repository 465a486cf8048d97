"""The animator's edits as one Qt-free API: each builds a `SetEdit` and hands it to `push`.

The window passes its QUndoStack bridge as `push`; tests and scripts can pass
`commands.History().push`. Live edits (a goal or timing being dragged) go through
`begin_live` / `live` / `end_live`: the document follows every mouse move, and the whole drag
becomes one command when the mouse is released.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from defmove_gui import commands as cmd
from defmove_gui import scene
from defmove_gui.document import Document, Selection
from solver.sets.model import ConstraintSet, Goal, Recruit, Timing

Push = Callable[[cmd.SetEdit], None]

# A new goal ramps in and out over this long around the current frame (seconds).
GOAL_RAMP = 0.25
GOAL_HOLD = 0.25


class EditActions:
    """Every edit of the constraint set the editor offers (see the module docstring)."""

    def __init__(self, doc: Document, push: Push):
        self.doc = doc
        self.push = push
        self._live: tuple[str, ConstraintSet, Selection] | None = None

    # ------------------------------------------------------------------ helpers
    def _commit(
        self,
        label: str,
        after: ConstraintSet,
        *,
        selection: Selection | None = None,
        merge_key: str | None = None,
    ) -> None:
        if after == self.doc.cset:
            return
        self.push(cmd.set_edit(self.doc, label, after, selection=selection, merge_key=merge_key))

    def _name(self, k: int) -> str:
        return self.doc.cset.constraints[k].name

    # ------------------------------------------------------------------ constraints
    def add_constraint(self, joint: int) -> int:
        """A point constraint on `joint` (one level below the others); selects it."""
        name = self.doc.clip.skeleton.names[joint]  # type: ignore[union-attr]
        after, k = cmd.add_constraint_edit(self.doc.cset, name)
        self._commit(
            f"Add constraint on {name}",
            after,
            selection=Selection(joint=joint, constraint=k, goal=-1),
        )
        return k

    def remove_constraint(self, k: int) -> None:
        after = cmd.remove_constraint_edit(self.doc.cset, k)
        sel = Selection(self.doc.selection.joint, min(k, len(after.constraints) - 1), -1)
        self._commit(f"Remove constraint {self._name(k)}", after, selection=sel)

    def duplicate_constraint(self, k: int) -> int:
        after, new = cmd.duplicate_constraint_edit(self.doc.cset, k)
        self._commit(
            f"Duplicate constraint {self._name(k)}",
            after,
            selection=Selection(self.doc.selection.joint, new, -1),
        )
        return new

    def set_constraint(self, k: int, label: str, *, merge: bool = False, **changes: object) -> None:
        """Change fields of constraint k (`merge`: fold repeated changes of the same fields)."""
        after = cmd.constraint_field_edit(self.doc.cset, k, **changes)
        key = f"c{k}:{','.join(sorted(changes))}" if merge else None
        self._commit(f"{label} of {self._name(k)}", after, merge_key=key)

    def set_priority(self, k: int, priority: int) -> None:
        self.set_constraint(k, f"Priority {priority}", merge=True, priority=int(priority))

    def set_recruit(self, k: int, recruit: Recruit) -> None:
        after = cmd.set_recruit_edit(self.doc.cset, k, recruit)
        self._commit(f"Recruit of {self._name(k)}", after)

    # ------------------------------------------------------------------ goals
    def default_timing(self) -> Timing:
        """Fully on at the current frame, easing in and out over GOAL_RAMP seconds."""
        t = self.doc.time
        end = self.doc.clip.duration if self.doc.clip is not None else t
        raw = [t - GOAL_HOLD - GOAL_RAMP, t - GOAL_HOLD, t + GOAL_HOLD, t + GOAL_HOLD + GOAL_RAMP]
        return cmd.ordered_timing([min(max(x, 0.0), end) for x in raw])

    def effector_value(self, k: int, frame: str = "world") -> tuple[float, float, float]:
        """The effector's position on the current frame (edited motion), in the set's units,
        as a position-goal target in `frame` (world or a joint name)."""
        doc = self.doc
        p = scene.effector_point(doc, k, doc.edited_pose_at(doc.frame))[0]
        if frame == "world":
            v = p / doc.set_to_clip
            return (float(v[0]), float(v[1]), float(v[2]))
        from solver.kinematics import to_joint_frame
        from solver.names.hanim import resolve_joint

        fi = resolve_joint(list(doc.clip.skeleton.names), frame)  # type: ignore[union-attr]
        local = to_joint_frame(doc.edited_pose_at(doc.frame), fi, p[None])[0] / doc.set_to_clip
        return (float(local[0]), float(local[1]), float(local[2]))

    def add_goal(self, k: int, kind: str = "position", frame: str = "world") -> int:
        """A goal on constraint k, active around the current frame; a position goal starts at
        the effector's current position (so adding it changes nothing until it is moved), an
        offset goal at a zero offset."""
        c = self.doc.cset.constraints[k]
        if c.constrain == "orientation":  # v2: Ctrl+G on an orientation constraint
            return self.add_rotation_goal(
                k, kind if kind in ("orientation", "turn") else "orientation", frame
            )
        if c.constrain == "aim":  # v2: a point to look at, ahead along the aim axis
            kind, value = "position", self.aim_default_target(k, frame)
        else:
            value = self.effector_value(k, frame) if kind == "position" else (0.0, 0.0, 0.0)
        goal = Goal(kind=kind, value=value, timing=self.default_timing(), frame=frame)  # type: ignore[arg-type]
        return self._add_goal(k, goal)

    def _add_goal(self, k: int, goal: Goal) -> int:
        """Add `goal` to constraint k as one undo step, selected; returns its index."""
        after, g = cmd.add_goal_edit(self.doc.cset, k, goal)
        self._commit(
            f"Add {goal.kind} goal to {self._name(k)}",
            after,
            selection=Selection(self.doc.selection.joint, k, g),
        )
        return g

    def remove_goal(self, k: int, g: int) -> None:
        after = cmd.remove_goal_edit(self.doc.cset, k, g)
        left = len(after.constraints[k].goals)
        sel = Selection(self.doc.selection.joint, k, min(g, left - 1))
        self._commit(f"Remove goal {g + 1} of {self._name(k)}", after, selection=sel)

    def set_goal(
        self, k: int, g: int, label: str, *, merge: bool = False, **changes: object
    ) -> None:
        after = cmd.goal_field_edit(self.doc.cset, k, g, **changes)
        key = f"g{k}.{g}:{','.join(sorted(changes))}" if merge else None
        self._commit(f"{label} of goal {g + 1} of {self._name(k)}", after, merge_key=key)

    def set_goal_timing(self, k: int, g: int, timing: Sequence[float]) -> None:
        self.set_goal(k, g, "Timing", merge=True, timing=cmd.ordered_timing(timing))

    def set_goal_value(self, k: int, g: int, value: Sequence[float]) -> None:
        self.set_goal(k, g, "Value", merge=True, value=cmd.vec3(value))

    def set_goal_frame(self, k: int, g: int, frame: str) -> None:
        """Express the goal in another frame, keeping where it is on the current frame."""
        goal = self.doc.cset.constraints[k].goals[g]
        if goal.kind in ("orientation", "turn"):
            # an orientation constraint's goals share one frame (v2): all of them move to it,
            # each keeping its target on this frame
            if goal.frame != frame:
                after = self.doc.cset
                for i, other in enumerate(self.doc.cset.constraints[k].goals):
                    world = self._rotation_world(k, i)
                    value = self._rotation_value_for(k, frame, other.kind, world)
                    after = cmd.goal_field_edit(after, k, i, frame=frame, value=value)
                self._commit(f"Frame {frame} of the goals of {self._name(k)}", after)
            return
        world = scene.goal_world(self.doc, k, g)
        moved = cmd.goal_field_edit(self.doc.cset, k, g, frame=frame)
        bound = self.doc.bind(moved)
        value = scene.goal_value_for_world(self.doc, k, g, world, bound=bound)
        after = cmd.goal_field_edit(moved, k, g, value=value)
        if goal.frame != frame:
            self._commit(f"Frame {frame} of goal {g + 1} of {self._name(k)}", after)

    def set_goal_kind(self, k: int, g: int, kind: str) -> None:
        """Make the goal a position or an offset goal, keeping where it is on this frame."""
        goal = self.doc.cset.constraints[k].goals[g]
        if goal.kind == kind:
            return
        if goal.kind in ("orientation", "turn") or kind in ("orientation", "turn"):
            if {goal.kind, kind} <= {"orientation", "turn"}:
                value = self._rotation_value_for(k, goal.frame, kind, self._rotation_world(k, g))
                after = cmd.goal_field_edit(self.doc.cset, k, g, kind=kind, value=value)
                self._commit(f"Make goal {g + 1} of {self._name(k)} a {kind} goal", after)
            return
        world = scene.goal_world(self.doc, k, g)
        changed = cmd.goal_field_edit(self.doc.cset, k, g, kind=kind)
        value = scene.goal_value_for_world(self.doc, k, g, world, bound=self.doc.bind(changed))
        after = cmd.goal_field_edit(changed, k, g, value=value)
        self._commit(f"Make goal {g + 1} of {self._name(k)} a {kind} goal", after)

    def set_goal_to_effector(self, k: int, g: int) -> None:
        goal = self.doc.cset.constraints[k].goals[g]
        if goal.kind in ("orientation", "turn"):
            self.take_current_orientation(k, g)
            return
        zero = (0.0, 0.0, 0.0)
        value = self.effector_value(k, goal.frame) if goal.kind == "position" else zero
        self.set_goal(k, g, "Goal to effector", value=value)

    # ------------------------------------------------------------------ v2 kinds (issue 10)
    def up_vector(self) -> tuple[float, float, float]:
        """The clip's up axis as a clip-world unit vector (the floor's normal)."""
        up = self.doc.units().up.strip().lower()
        sign = -1.0 if up.startswith("-") else 1.0
        v = [0.0, 0.0, 0.0]
        v["xyz".index(up.lstrip("+-"))] = sign
        return (v[0], v[1], v[2])

    def default_aim_axis(self, joint: int) -> tuple[float, float, float]:
        """The joint's local axis (a signed X, Y or Z) that points most nearly where the
        character faces on the current frame: what a look-at usually aims (the face)."""
        from solver.names.hanim import hanim_names

        doc = self.doc
        names = list(doc.clip.skeleton.names)  # type: ignore[union-attr]
        hanim = hanim_names(names)
        pose = doc.edited_pose_at(doc.frame)
        up = np.array(self.up_vector())
        forward = None
        for left, right in (("l_hip", "r_hip"), ("l_shoulder", "r_shoulder")):
            if left in hanim and right in hanim:
                side = pose.p_world[0, hanim.index(left)] - pose.p_world[0, hanim.index(right)]
                forward = np.cross(side, up)
                break
        if forward is None or np.linalg.norm(forward) < 1e-9:
            return (0.0, 0.0, 1.0)
        local = pose.R_world[0, joint].T @ (forward / np.linalg.norm(forward))
        i = int(np.argmax(np.abs(local)))
        axis = [0.0, 0.0, 0.0]
        axis[i] = 1.0 if local[i] > 0 else -1.0
        return (axis[0], axis[1], axis[2])

    def add_kind_constraint(self, joint: int, kind: str) -> int:
        """A constraint of `kind` (`commands.CONSTRAINT_KINDS`) on `joint` (the centre of
        mass needs no joint: `joint` may be -1), one level below the others; selects it.
        Joint constraints recruit the joint's limb (`solver.names.limbs.limb_recruit`)."""
        from solver.names.limbs import limb_recruit

        skel = self.doc.clip.skeleton  # type: ignore[union-attr]
        if kind == "point":
            return self.add_constraint(joint)
        name = skel.names[joint] if joint >= 0 else "centre_of_mass"
        recruit = limb_recruit(skel, joint).recruit if joint >= 0 else "root"
        axis = self.default_aim_axis(joint) if kind == "aim" else (0.0, 0.0, 1.0)
        after, k = cmd.add_kind_constraint_edit(
            self.doc.cset, kind, name, recruit=recruit, aim_axis=axis, up=self.up_vector()
        )
        label = "centre of mass" if kind == "centre of mass" else f"{kind} of {name}"
        self._commit(
            f"Add constraint: {label}",
            after,
            selection=Selection(joint=joint, constraint=k, goal=-1),
        )
        return k

    def set_constraint_kind(self, k: int, kind: str) -> None:
        """Make constraint k a point, orientation, aim or centre-of-mass constraint (goals the
        new kind cannot take are dropped; undo brings them back)."""
        c = self.doc.cset.constraints[k]
        skel = self.doc.clip.skeleton  # type: ignore[union-attr]
        joint = self.doc.selection.joint
        fallback = skel.names[joint if joint >= 0 else 0]
        joint_name = fallback if c.is_centre_of_mass else c.effector
        j = int(self.doc.bound.constraints[k].effector)  # type: ignore[union-attr]
        axis = self.default_aim_axis(j) if kind == "aim" else (0.0, 0.0, 1.0)
        after = cmd.change_kind_edit(
            self.doc.cset, k, kind, joint=joint_name, aim_axis=axis, up=self.up_vector()
        )
        self._commit(f"Make {self._name(k)} a {kind} constraint", after)

    def _frame_rotation(self, frame: str, pose) -> np.ndarray:
        """(3, 3) world orientation of goal frame `frame` (world: identity) in a 1-frame pose."""
        if frame == "world":
            return np.eye(3)
        from solver.names.hanim import resolve_joint

        fi = resolve_joint(list(self.doc.clip.skeleton.names), frame)  # type: ignore[union-attr]
        return pose.R_world[0, fi]

    def orientation_value(
        self, k: int, frame: str = "world", kind: str = "orientation"
    ) -> tuple[float, float, float, float]:
        """The effector's orientation on the current frame (edited motion) as an orientation
        goal's rotation [x, y, z, w] in `frame`; for a "turn" goal the rotation that takes the
        original orientation there (so the goal changes nothing on this frame)."""
        from scipy.spatial.transform import Rotation

        doc = self.doc
        j = int(doc.bound.constraints[k].effector)  # type: ignore[union-attr]
        edited = doc.edited_pose_at(doc.frame)
        current = self._frame_rotation(frame, edited).T @ edited.R_world[0, j]
        if kind == "turn":
            original = doc.original_pose_at(doc.frame)
            q0 = self._frame_rotation(frame, original).T @ original.R_world[0, j]
            current = current @ q0.T
        q = Rotation.from_matrix(current).as_quat()
        return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))

    def _original_in_frame(self, k: int, frame: str) -> np.ndarray:
        """(3, 3) the effector's ORIGINAL orientation on the current frame in goal frame
        `frame` (the q0 of a turn goal)."""
        doc = self.doc
        original = doc.original_pose_at(doc.frame)
        j = int(doc.bound.constraints[k].effector)  # type: ignore[union-attr]
        return self._frame_rotation(frame, original).T @ original.R_world[0, j]

    def _rotation_world(self, k: int, g: int) -> np.ndarray:
        """(3, 3) world target orientation of rotation goal g of constraint k on this frame."""
        from scipy.spatial.transform import Rotation

        goal = self.doc.cset.constraints[k].goals[g]
        R = Rotation.from_quat(np.asarray(goal.value, dtype=float)).as_matrix()
        if goal.kind == "turn":
            R = R @ self._original_in_frame(k, goal.frame)
        edited = self.doc.edited_pose_at(self.doc.frame)
        return self._frame_rotation(goal.frame, edited) @ R

    def _rotation_value_for(
        self, k: int, frame: str, kind: str, world: np.ndarray
    ) -> tuple[float, float, float, float]:
        """The rotation [x, y, z, w] of a goal of `kind` in `frame` whose target on this frame
        is the world orientation `world` (3, 3): the inverse of `_rotation_world`."""
        from scipy.spatial.transform import Rotation

        edited = self.doc.edited_pose_at(self.doc.frame)
        local = self._frame_rotation(frame, edited).T @ world
        if kind == "turn":
            local = local @ self._original_in_frame(k, frame).T
        q = Rotation.from_matrix(local).as_quat()
        return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))

    def aim_default_target(self, k: int, frame: str = "world") -> tuple[float, float, float]:
        """A point straight along the aim axis from the effector point (a fifth of the figure's
        size away) on the current frame, in the set's units and `frame`: an aim goal there
        changes nothing until it is moved."""
        from solver.files.units import skeleton_size
        from solver.kinematics import point_in_joint, to_joint_frame

        doc = self.doc
        bc = doc.bound.constraints[k]  # type: ignore[union-attr]
        pose = doc.edited_pose_at(doc.frame)
        eff = point_in_joint(pose, bc.effector, bc.offset)[0]
        axis = pose.R_world[0, bc.effector] @ np.asarray(bc.aim_axis, dtype=float)
        world = eff + 0.2 * skeleton_size(doc.clip.skeleton) * axis  # type: ignore[union-attr]
        if frame != "world":
            from solver.names.hanim import resolve_joint

            fi = resolve_joint(list(doc.clip.skeleton.names), frame)  # type: ignore[union-attr]
            world = to_joint_frame(pose, fi, world[None])[0]
        v = world / doc.set_to_clip
        return (float(v[0]), float(v[1]), float(v[2]))

    def add_rotation_goal(self, k: int, kind: str = "orientation", frame: str = "world") -> int:
        """An orientation or turn goal on orientation constraint k, active around the current
        frame, at the effector's current orientation (it changes nothing until edited). In the
        frame of the constraint's other goals, if it has any (they share one)."""
        others = self.doc.cset.constraints[k].goals
        if others:
            frame = others[0].frame
        goal = Goal(
            kind=kind,  # type: ignore[arg-type]
            value=self.orientation_value(k, frame, kind),
            timing=self.default_timing(),
            frame=frame,
        )
        return self._add_goal(k, goal)

    def set_goal_rotation(self, k: int, g: int, rotation, *, merge: bool = True) -> None:
        """The rotation [x, y, z, w] of an orientation or turn goal (typed angles merge)."""
        q = np.asarray(rotation, dtype=float)
        q = q / np.linalg.norm(q)
        value = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        self.set_goal(k, g, "Rotation", merge=merge, value=value)

    def take_current_orientation(self, k: int, g: int) -> None:
        """Goal g of orientation constraint k becomes the effector's orientation now."""
        goal = self.doc.cset.constraints[k].goals[g]
        value = self.orientation_value(k, goal.frame, goal.kind)
        self.set_goal(k, g, "Take the current orientation", value=value)

    def live_goal_rotation(self, k: int, g: int, start, axis: int, angle: float) -> None:
        """Show goal g of orientation constraint k turned by `angle` radians about its own
        axis `axis` (0, 1, 2) from rotation `start` [x, y, z, w] (the gizmo drag, live)."""
        from defmove_gui.viewport.rotate_gizmo import turned_about_own_axis

        goal = self.doc.cset.constraints[k].goals[g]
        q0 = None
        if goal.kind == "turn":
            doc = self.doc
            original = doc.original_pose_at(doc.frame)
            j = int(doc.bound.constraints[k].effector)  # type: ignore[union-attr]
            q0 = self._frame_rotation(goal.frame, original).T @ original.R_world[0, j]
        value = turned_about_own_axis(start, axis, angle, q0)
        self.live(cmd.goal_field_edit(self.doc.cset, k, g, value=value))

    # ------------------------------------------------------------------ set
    def set_preserve(self, preserve: bool) -> None:
        self._commit(
            "Preserve joint angles " + ("on" if preserve else "off"),
            cmd.set_preserve_edit(self.doc.cset, preserve),
        )

    def set_limits(self, limits: Mapping[str, Mapping[str, tuple[float, float]]]) -> None:
        self._commit("Joint limits", cmd.set_limits_edit(self.doc.cset, limits))

    # ------------------------------------------------------------------ live drags
    def begin_live(self, label: str) -> None:
        self._live = (label, self.doc.cset, self.doc.selection)

    @property
    def live_active(self) -> bool:
        return self._live is not None

    def live(self, after: ConstraintSet) -> None:
        """Show `after` at once (no command yet)."""
        if self._live is None:
            self.begin_live("Edit")
        if after != self.doc.cset:
            self.doc.replace_set(after)

    def live_goal_world(self, k: int, g: int, world: np.ndarray) -> None:
        value = scene.goal_value_for_world(self.doc, k, g, world)
        self.live(cmd.goal_field_edit(self.doc.cset, k, g, value=value))

    def live_goal_timing(self, k: int, g: int, timing: Sequence[float]) -> None:
        self.live(cmd.goal_field_edit(self.doc.cset, k, g, timing=cmd.ordered_timing(timing)))

    def end_live(self) -> None:
        """One command from the set before the drag to the set now (nothing if unchanged)."""
        if self._live is None:
            return
        label, before, sel_before = self._live
        self._live = None
        if self.doc.cset == before:
            return
        doc = self.doc
        self.push(cmd.SetEdit(doc, label, before, doc.cset, sel_before, doc.selection))

    def cancel_live(self) -> None:
        if self._live is not None:
            _label, before, sel = self._live
            self._live = None
            self.doc.replace_set(before, selection=sel)
