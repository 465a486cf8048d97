"""Editing through the real window: pick, add, retime, reprioritise, drag a goal, undo, redo."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

from defmove_gui import scene
from solver.kinematics import point_in_joint
from tests.gui.conftest import drag, mouse, press_escape, start_drag, undo_all, wait_solved

PICK_RADIUS = 9.0  # the view's pick radius in pixels


def settle(qtbot, w) -> None:
    """Let queued view refreshes run."""
    QApplication.processEvents()
    qtbot.wait(10)


def pickable_joint(w) -> tuple[int, np.ndarray]:
    """A joint whose screen position is clear of every other joint (so a click means it)."""
    view = w.view
    xy = view.project_clip_points(w.doc.edited_pose_at(w.doc.frame).p_world[0])
    names = w.doc.clip.skeleton.names
    for name in ("lForeArm", "lShin", "rShin", "lShldr", "head"):
        j = names.index(name)
        d = np.linalg.norm(xy - xy[j], axis=1)
        d[j] = np.inf
        inside = 0 <= xy[j][0] < view.width() and 0 <= xy[j][1] < view.height()
        if inside and d.min() > 2.5 * PICK_RADIUS:
            return j, xy[j]
    raise AssertionError("no joint stands clear on screen")


def test_shortcuts_are_the_documented_ones(window):
    w = window
    assert w.menus.add_constraint_action.shortcut() == QKeySequence("Ctrl+K")
    assert w.menus.add_goal_action.shortcut() == QKeySequence("Ctrl+G")
    assert w.menus.duplicate_action.shortcut() == QKeySequence("Ctrl+D")
    assert w.menus.delete_action.shortcut() == QKeySequence(QKeySequence.StandardKey.Delete)
    assert w.menus.undo_action.shortcut() == QKeySequence("Ctrl+Z")
    assert QKeySequence("Ctrl+Shift+Z") in w.menus.redo_action.shortcuts()
    assert w.menus.play_action.shortcut() == QKeySequence("Space")


def test_pick_a_joint_add_a_constraint_and_goal_then_retime_reprioritise_and_undo(window, qtbot):
    w = window
    w.doc.set_frame(w.doc.n_frames // 2)
    settle(qtbot, w)
    j, xy = pickable_joint(w)
    mouse(w.view, "press", xy)
    mouse(w.view, "release", xy)
    assert w.doc.selection.joint == j
    assert w.tree.tree.currentItem().text(0) == w.doc.clip.skeleton.names[j]
    states = [w.doc.cset]

    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)  # shortcuts need the active window
    QTest.keyClick(w.view, Qt.Key.Key_K, Qt.KeyboardModifier.ControlModifier)  # add constraint
    name = w.doc.clip.skeleton.names[j]
    assert [c.name for c in w.doc.cset.constraints] == ["right elbow", "right wrist", name]
    k = 2
    assert w.doc.selection.constraint == k and w.doc.cset.constraints[k].priority == 3
    assert w.panel.list.currentItem().text() == f"{name} · P3"
    states.append(w.doc.cset)

    w.menus.add_goal_action.trigger()  # Ctrl+G: a goal at the effector's current position
    goal = w.doc.cset.constraints[k].goals[0]
    effector = scene.effector_point(w.doc, k, w.doc.edited_pose_at(w.doc.frame))[0]
    np.testing.assert_allclose(goal.value, effector, atol=1e-9)
    assert len(w.timeline.rows) == 3 and w.doc.selection.goal == 0
    states.append(w.doc.cset)

    w.panel.constraint.priority_spin.setValue(1)  # the animator types a priority
    assert w.doc.cset.constraints[k].priority == 1
    assert w.panel.list.item(0).text().endswith("P1")  # the list re-sorts
    states.append(w.doc.cset)

    w.panel.goals.timing_spins[3].setValue(goal.timing[3] + 0.05)  # t3 later
    w.panel.goals.timing_spins[0].setValue(0.0)  # t0 at the start
    timing = w.doc.cset.constraints[k].goals[0].timing
    assert timing[0] == 0.0 and timing[3] == round(goal.timing[3] + 0.05, 3)
    states.append(w.doc.cset)

    labels = [w.undo_stack.text(i) for i in range(w.undo_stack.count())]
    assert labels[0] == f"Add constraint on {name}"
    assert labels[1].startswith("Add position goal") and labels[2].startswith("Priority 1")
    assert w.menus.undo_action.text().startswith("&Undo") or "Undo" in w.menus.undo_action.text()
    # one undo step per edit (the two timing fields typed in a row merge into one)
    assert w.undo_stack.count() == len(states) - 1
    for expected in reversed(states[:-1]):
        w.menus.undo_action.trigger()
        assert w.doc.cset == expected
    assert not w.dirty and "*" not in w.windowTitle()
    for expected in states[1:]:
        w.menus.redo_action.trigger()
        assert w.doc.cset == expected
    assert w.dirty and "*" in w.windowTitle()
    wait_solved(qtbot, w)


def test_dragging_a_goal_in_the_view_moves_it_and_the_solved_pose_follows(window, view_spy, qtbot):
    w = window
    doc = w.doc
    doc.set_frame(doc.n_frames // 2)  # both goals fully on
    settle(qtbot, w)
    wrist = doc.clip.skeleton.names.index("rHand")
    before_pose = doc.edited_pose_at(doc.frame).p_world[0, wrist].copy()
    goal_before = scene.goal_world(doc, 1, 0)
    start = w.view.project_clip_points(goal_before[None])[0]
    other = w.view.project_clip_points(scene.goal_world(doc, 0, 0)[None])[0]
    assert np.linalg.norm(start - other) > 2 * PICK_RADIUS, "markers overlap on screen"
    drag(w.view, start, start + np.array([60.0, -40.0]))
    assert w.undo_stack.count() == 1
    assert w.undo_stack.text(0) == "Move goal 1 of right wrist"
    goal_after = scene.goal_world(doc, 1, 0)
    moved = goal_after - goal_before
    assert np.linalg.norm(moved) > 5.0
    np.testing.assert_allclose(
        w.panel.goals.value_field.value(), doc.cset.constraints[1].goals[0].value, atol=1e-3
    )
    wait_solved(qtbot, w)
    after_pose = doc.edited_pose_at(doc.frame).p_world[0, wrist].copy()
    settle(qtbot, w)
    np.testing.assert_allclose(view_spy.pose[wrist], after_pose)  # the view shows it
    # the wrist (priority 2, under the elbow goal) follows the goal part of the way at least
    assert np.dot(after_pose - before_pose, moved) > 0.25 * np.dot(moved, moved)
    # undo: the goal and the pose come back exactly; redo: they go again
    w.menus.undo_action.trigger()
    np.testing.assert_allclose(scene.goal_world(doc, 1, 0), goal_before, atol=1e-9)
    wait_solved(qtbot, w)
    np.testing.assert_allclose(
        doc.edited_pose_at(doc.frame).p_world[0, wrist], before_pose, atol=1e-6
    )
    w.menus.redo_action.trigger()
    wait_solved(qtbot, w)
    np.testing.assert_allclose(
        doc.edited_pose_at(doc.frame).p_world[0, wrist], after_pose, atol=1e-6
    )


def test_the_view_shows_the_current_frame_of_the_edited_motion(window, view_spy, qtbot):
    w = window
    doc = w.doc
    doc.set_frame(doc.n_frames // 2)
    settle(qtbot, w)
    np.testing.assert_allclose(view_spy.pose, doc.edited_pose_at(doc.frame).p_world[0])
    assert not np.allclose(view_spy.pose, doc.original_pose_at(doc.frame).p_world[0])
    markers = view_spy.markers
    assert [(m.constraint, m.goal) for m in markers] == [(0, 0), (1, 0)]
    assert all(m.activity == 1.0 for m in markers)
    np.testing.assert_allclose(
        markers[1].effector_position,
        point_in_joint(
            doc.edited_pose_at(doc.frame),
            doc.bound.constraints[1].effector,
            doc.bound.constraints[1].offset,
        )[0],
    )


def test_delete_and_duplicate_act_on_the_selection(window):
    w = window
    w.doc.select(constraint=1, goal=0)
    w.menus.delete_action.trigger()  # a goal is selected: the goal goes
    assert w.doc.cset.constraints[1].goals == () and len(w.doc.cset.constraints) == 2
    w.menus.delete_action.trigger()  # then the constraint
    assert [c.name for c in w.doc.cset.constraints] == ["right elbow"]
    w.doc.select(constraint=0)
    w.menus.duplicate_action.trigger()
    assert [c.name for c in w.doc.cset.constraints] == ["right elbow", "right elbow copy"]
    for _ in range(3):
        w.menus.undo_action.trigger()
    assert [len(c.goals) for c in w.doc.cset.constraints] == [1, 1]


def test_the_goal_inspector_add_buttons_add_a_goal_of_their_kind(window):
    w = window
    goals = w.panel.goals
    assert goals.add_position_button.text() == "+ Position"
    assert goals.add_offset_button.text() == "+ Offset"
    w.doc.select(constraint=0)
    goals.add_offset_button.click()
    goals.add_position_button.click()
    assert [g.kind for g in w.doc.cset.constraints[0].goals] == ["position", "offset", "position"]
    assert [g.kind for g in w.doc.cset.constraints[1].goals] == ["position"]


def test_inspector_edits_are_each_one_undoable_command(window, qtbot):
    w = window
    doc = w.doc
    p = w.panel
    doc.select(constraint=1, goal=0)
    start = doc.cset
    names = doc.clip.skeleton.names

    p.constraint.recruit_combo.setCurrentIndex(1)
    p.constraint.recruit_combo.activated.emit(1)  # "N nearest joints"
    p.constraint.recruit_spin.setValue(2)
    c = doc.cset.constraints[1]
    assert c.recruit == 2
    # the tree ticks the two recruited joints: the wrist's nearest ancestors
    assert w.tree.ticked() == sorted(
        [names[j] for j in doc.bound.constraints[1].recruit_joints], key=names.index
    )
    assert len(doc.bound.constraints[1].recruit_joints) == 2

    p.constraint.constrain_combo.setCurrentIndex(2)
    p.constraint.constrain_combo.activated.emit(2)  # plane, normal along y by default
    assert doc.cset.constraints[1].constrain == "plane"
    assert doc.cset.constraints[1].direction == (0.0, 1.0, 0.0)
    assert doc.bound.constraints[1].rows.shape == (1, 3)

    p.constraint.hold_check.setChecked(False)
    assert not doc.cset.constraints[1].hold_when_inactive
    p.set_options.preserve_check.setChecked(False)
    assert not doc.cset.preserve_joint_angles

    doc.select(joint=names.index("rForeArm"))
    p.set_options.add_limit_button.click()
    limits = doc.cset.joint_limits["rForeArm"]
    assert len(limits) == 1
    ((channel, (lo, hi)),) = limits.items()
    col = list(doc.clip.skeleton.columns(names.index("rForeArm")))[
        doc.clip.skeleton.joints[names.index("rForeArm")].channels.index(channel)
    ]
    assert (lo, hi) == (doc.clip.channels[:, col].min(), doc.clip.channels[:, col].max())
    p.set_options.limits_table.item(0, 3).setText("5")  # the animator types a new maximum
    assert doc.cset.joint_limits["rForeArm"][channel] == (lo, 5.0)

    # a mobile frame: the wrist goal rides on the chest, staying where it is now
    doc.select(constraint=1, goal=0)
    before = scene.goal_world(doc, 1, 0)
    p.goals.frame_combo.setCurrentIndex(p.goals.frame_combo.findText("chest"))
    p.goals.frame_combo.activated.emit(p.goals.frame_combo.findText("chest"))
    assert doc.cset.constraints[1].goals[0].frame == "chest"
    np.testing.assert_allclose(scene.goal_world(doc, 1, 0), before, atol=1e-9)

    # recruit mode, N, constrain, hold, preserve, add limit, edit limit, frame
    undo_all(qtbot, w, 8, start)


def test_ticking_joints_in_the_tree_recruits_exactly_them(window):
    w = window
    doc = w.doc
    names = doc.clip.skeleton.names
    doc.select(constraint=1)
    w.tree.items[names.index("chest")].setCheckState(0, Qt.CheckState.Unchecked)
    c = doc.cset.constraints[1]
    assert isinstance(c.recruit, tuple) and "chest" not in c.recruit and "rShldr" in c.recruit
    assert names.index("chest") not in doc.bound.constraints[1].recruit_joints


def test_escape_cancels_a_goal_drag_in_the_view(window, view_spy, qtbot):
    w = window
    doc = w.doc
    doc.set_frame(doc.n_frames // 2)
    settle(qtbot, w)
    before = doc.cset
    goal_before = scene.goal_world(doc, 1, 0)
    start = w.view.project_clip_points(goal_before[None])[0]
    start_drag(w.view, start, (15.0, -10.0))
    assert doc.cset != before  # shown live while dragging
    press_escape(qtbot, w, w.view)
    assert doc.cset == before  # put back at once
    mouse(w.view, "move", start + np.array([90.0, -60.0]))  # the rest of the drag is ignored
    mouse(w.view, "release", start + np.array([90.0, -60.0]))
    QApplication.processEvents()
    assert doc.cset == before and w.undo_stack.count() == 0
    np.testing.assert_allclose(scene.goal_world(doc, 1, 0), goal_before, atol=1e-12)
    settle(qtbot, w)
    shown = [m for m in view_spy.markers if (m.constraint, m.goal) == (1, 0)]
    np.testing.assert_allclose(shown[0].position, goal_before, atol=1e-9)  # marker back too
    # the next drag works as usual
    drag(w.view, start, start + np.array([40.0, -30.0]))
    assert w.undo_stack.count() == 1 and w.undo_stack.text(0) == "Move goal 1 of right wrist"
    wait_solved(qtbot, w)
