"""Issue 10 in the editor: orientation, aim and centre-of-mass constraints added from the
inspector and the joints' context menus, orientation goals in Euler angles and by the rotate
gizmo (one drag, one undo step), aims and the centre of mass drawn, the error plot in degrees,
save and reload, and the editor's clip equal to `defmove apply`'s."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtWidgets import QApplication
from scipy.spatial.transform import Rotation

from defmove_gui import scene
from defmove_gui.commands import constraint_kind
from defmove_gui.widgets.rotation_field import euler_degrees, quaternion
from solver.files.bvh import read_bvh
from solver.ik.edit import edit_clip
from solver.kinematics import forward_kinematics
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set, round_timings, save_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.gui.conftest import farthest_from, mouse, wait_solved


def v2_set(clip_path) -> ConstraintSet:
    """The v2 demo's kind of edit on the short dance: feet and the centre of mass held at P1,
    the left hand turned 40 degrees about up at P2, the head looking at a point at P3."""
    clip = read_bvh(clip_path)
    names = clip.skeleton.names
    pose = forward_kinematics(clip.skeleton, clip.channels)
    mid = clip.n_frames // 2
    T = clip.duration
    timing = (0.15 * T, 0.35 * T, 0.65 * T, 0.85 * T)
    hand = pose.R_world[mid, names.index("lHand")]
    turned = Rotation.from_euler("y", 40, degrees=True).as_matrix() @ hand
    q = tuple(float(x) for x in Rotation.from_matrix(turned).as_quat())
    look = pose.p_world[mid, names.index("head")] + np.array([30.0, -10.0, 40.0])
    return ConstraintSet(
        constraints=(
            Constraint("left foot", "lFoot", 1),
            Constraint("right foot", "rFoot", 1),
            Constraint("balance", "centre_of_mass", 1, constrain="line", direction=(0.0, 1.0, 0.0)),
            Constraint(
                "left palm",
                "lHand",
                2,
                constrain="orientation",
                goals=(Goal("orientation", q, timing),),
            ),
            Constraint(
                "look",
                "head",
                3,
                constrain="aim",
                direction=(0.0, 0.0, 1.0),
                goals=(Goal("position", tuple(map(float, look)), timing),),
            ),
        )
    )


@pytest.fixture
def v2_window(make_window, clip_path, tmp_path, qtbot):
    path = tmp_path / "v2.json"
    save_constraint_set(v2_set(clip_path), path)
    w = make_window()
    assert w.files.load(clip_path, path), w.errors_shown
    w.doc.set_frame(w.doc.n_frames // 2)
    wait_solved(qtbot, w)
    return w


def joint(w, name: str) -> int:
    return list(w.doc.clip.skeleton.names).index(name)


def select_palm_goal(w) -> int:
    """Select the first goal of the v2 set's "left palm" (orientation) and redraw the view, so
    that its rotate gizmo's rings are up; returns the palm's constraint index."""
    palm = [c.name for c in w.doc.cset.constraints].index("left palm")
    w.doc.select(constraint=palm, goal=0)
    w.view_link.refresh_view()
    return palm


def click(qtbot, widget) -> None:
    qtbot.mouseClick(widget, Qt.MouseButton.LeftButton)
    QApplication.processEvents()


# ---------------------------------------------------------------------- adding each kind
def test_add_each_kind_from_the_inspector_shows_its_fields_and_undoes(window, qtbot):
    w = window
    start = w.doc.cset
    inspector = w.panel.constraint
    buttons = inspector.add_buttons.buttons
    form = inspector._form
    hand = joint(w, "lHand")
    w.doc.select(joint=hand)
    click(qtbot, buttons["orientation"])
    c = w.doc.constraint()
    assert constraint_kind(c) == "orientation" and c.effector == "lHand"
    assert inspector.kind_combo.currentText() == "orientation"
    assert not form.isRowVisible(inspector.offset_field)
    assert not form.isRowVisible(inspector.constrain_combo)
    assert form.isRowVisible(inspector.effector_combo)

    w.doc.select(joint=joint(w, "head"))
    click(qtbot, buttons["aim"])
    c = w.doc.constraint()
    assert c.constrain == "aim" and c.effector == "head"
    assert form.isRowVisible(inspector.aim_field)
    axis = np.array(inspector.aim_field.value())
    assert np.count_nonzero(axis) == 1 and abs(axis).sum() == 1.0  # a signed joint axis
    # the head's axis chosen points where the character faces
    inspector.aim_field.boxes[1].setValue(axis[1] + 2.0)  # the animator types another axis
    assert w.doc.constraint().direction[1] == axis[1] + 2.0

    click(qtbot, buttons["centre of mass"])
    c = w.doc.constraint()
    assert c.is_centre_of_mass and c.constrain == "line" and c.direction == (0.0, 1.0, 0.0)
    assert c.recruit == "root"
    assert inspector.kind_combo.currentText() == "centre of mass"
    assert not form.isRowVisible(inspector.effector_combo)
    assert not form.isRowVisible(inspector.offset_field)
    assert form.isRowVisible(inspector.whole_body)
    assert w.doc.bound.constraints[w.doc.selection.constraint].task == "com"

    # the kind combo turns a constraint into another kind (one undo step)
    k = w.doc.selection.constraint
    inspector.kind_combo.activated.emit(0)  # point
    assert w.doc.cset.constraints[k].constrain == "point"
    assert not w.doc.cset.constraints[k].is_centre_of_mass
    wait_solved(qtbot, w)
    count = w.undo_stack.count()
    assert count == 5  # orientation, aim, aim axis, centre of mass, kind
    for _ in range(count):
        w.menus.undo_action.trigger()
    assert w.doc.cset == start
    for _ in range(count):
        w.menus.redo_action.trigger()
    assert [constraint_kind(c) for c in w.doc.cset.constraints[2:]] == [
        "orientation",
        "aim",
        "point",
    ]
    wait_solved(qtbot, w)


def test_the_joint_context_menu_in_the_view_and_the_tree_adds_each_kind(window, qtbot):
    w = window
    qtbot.waitUntil(lambda: len(w.view._pose) > 0, timeout=5000)
    head = joint(w, "head")
    xy = w.view.project_clip_points(w.doc.edited_pose_at(w.doc.frame).p_world[0, head][None])[0]
    assert w.view.pick_joint(tuple(xy)) == head
    # a right click that does not move (a right drag orbits)
    mouse(w.view, "press", xy, button=Qt.MouseButton.RightButton)
    mouse(w.view, "release", xy, button=Qt.MouseButton.RightButton)
    menu = w.view_link.context_menu
    assert menu is not None and w.doc.selection.joint == head
    actions = {a.data(): a for a in menu.actions() if a.data()}
    assert set(actions) == {"point", "orientation", "aim", "centre of mass"}
    assert all(a.isEnabled() for a in actions.values())
    menu.close()
    actions["aim"].trigger()
    assert w.doc.constraint().constrain == "aim" and w.doc.constraint().effector == "head"

    # the skeleton tree: a right click on a joint's row
    item = w.tree.items[joint(w, "lHand")]
    w.tree.tree.scrollToItem(item)
    pos = w.tree.tree.visualItemRect(item).center()
    w.tree.tree.customContextMenuRequested.emit(pos)
    menu = w.view_link.context_menu
    assert w.doc.selection.joint == joint(w, "lHand")
    {a.data(): a for a in menu.actions() if a.data()}["orientation"].trigger()
    menu.close()
    assert w.doc.constraint().constrain == "orientation"
    assert w.doc.constraint().effector == "lHand"
    # on no joint, only the centre of mass can be added
    w.tree.tree.customContextMenuRequested.emit(QPoint(5, w.tree.tree.viewport().height() - 2))
    menu = w.view_link.context_menu
    enabled = {a.data() for a in menu.actions() if a.data() and a.isEnabled()}
    if w.tree.tree.itemAt(QPoint(5, w.tree.tree.viewport().height() - 2)) is None:
        assert enabled == {"centre of mass"}
    menu.close()
    assert w.undo_stack.count() == 2
    wait_solved(qtbot, w)


# ---------------------------------------------------------------------- orientation goals
def test_orientation_goal_euler_angles_take_current_and_save_reload(window, qtbot, tmp_path):
    w = window
    doc = w.doc
    w.doc.set_frame(doc.n_frames // 2)
    hand = joint(w, "lHand")
    doc.select(joint=hand)
    k = w.actions.add_kind_constraint(hand, "orientation")
    goals = w.panel.goals
    assert goals.add_position_button.text() == "+ Orientation"
    click(qtbot, goals.add_position_button)
    goal = doc.goal()
    assert goal.kind == "orientation"
    current = doc.edited_pose_at(doc.frame).R_world[0, hand]
    np.testing.assert_allclose(Rotation.from_quat(goal.value).as_matrix(), current, atol=1e-9)
    field = goals.rotation_field
    assert goals._form.isRowVisible(field) and not goals._form.isRowVisible(goals.value_field)
    assert field.order == "ZXY"  # the dance's own channel order, until the animator picks
    field.order_combo.setCurrentIndex(field.order_combo.findText("XYZ"))
    field.order_combo.activated.emit(field.order_combo.currentIndex())
    assert field.order == "XYZ"
    field.boxes[1].setValue(25.0)
    angles = field.angles()
    q = doc.goal().value
    np.testing.assert_allclose(
        Rotation.from_quat(q).as_matrix(),
        Rotation.from_quat(quaternion(angles, "XYZ")).as_matrix(),
        atol=1e-9,
    )
    assert field.angles()[1] == 25.0  # shown as typed
    np.testing.assert_allclose(euler_degrees(quaternion((10, 20, 30), "XYZ"), "XYZ"), (10, 20, 30))
    wait_solved(qtbot, w)
    # the error of the new orientation is an angle: the right axis, in degrees
    plot = w.error_plot
    assert k in plot.angle_curves
    assert "°" in plot.plot.getPlotItem().getAxis("right").labelText
    assert plot.plot.getPlotItem().getAxis("right").isVisible()
    assert "°" in plot.show_hover(doc.time)
    # take the current orientation back
    assert goals.to_effector_button.text() == "Take the current orientation"
    click(qtbot, goals.to_effector_button)
    current = doc.edited_pose_at(doc.frame).R_world[0, hand]
    np.testing.assert_allclose(Rotation.from_quat(doc.goal().value).as_matrix(), current, atol=1e-9)
    # a turn goal: kind switch keeps the target on this frame
    target = Rotation.from_quat(doc.goal().value).as_matrix()
    goals.kind_combo.activated.emit(goals.kind_combo.findText("turn"))
    g = doc.goal()
    assert g.kind == "turn"
    q0 = doc.original_pose_at(doc.frame).R_world[0, hand]
    np.testing.assert_allclose(Rotation.from_quat(g.value).as_matrix() @ q0, target, atol=1e-9)
    wait_solved(qtbot, w)
    # save: version 2 with the quaternion; reload: the same set
    out = tmp_path / "saved.json"
    assert w.files.save_set_to(out)
    doc_json = json.loads(out.read_text())
    assert doc_json["version"] == 2
    saved = doc_json["constraints"][k]
    assert saved["constrain"] == "orientation" and len(saved["goals"][0]["rotation"]) == 4
    assert load_constraint_set(out) == round_timings(doc.cset)  # timings to the microsecond
    cset = round_timings(doc.cset)
    assert w.files.open_set(out)
    assert w.doc.cset == cset
    wait_solved(qtbot, w)


# ---------------------------------------------------------------------- the rotate gizmo
def test_dragging_a_gizmo_ring_turns_the_goal_about_that_axis_as_one_undo_step(v2_window, qtbot):
    w = v2_window
    doc = w.doc
    view = w.view
    palm = select_palm_goal(w)
    rings = view.gizmo_rings
    assert len(rings) == 3
    hand = joint(w, "lHand")
    st = scene.view_state(doc)
    np.testing.assert_allclose(st.gizmo.centre, doc.edited_pose_at(doc.frame).p_world[0, hand])
    before = doc.cset
    start_R = Rotation.from_quat(doc.goal().value).as_matrix()
    # grab ring 1 (about the goal's own y) where it is far from the other rings on screen
    px = view.project_clip_points(rings[1])
    others = np.concatenate([view.project_clip_points(r) for r in (rings[0], rings[2])])
    i = farthest_from(px, others)
    grab = px[i]
    tangent = px[(i + 1) % (len(px) - 1)] - px[i]
    tangent = 30.0 * tangent / np.linalg.norm(tangent)
    mouse(view, "press", grab)
    assert view._ring_drag is not None and view._ring_drag.axis == 1
    for s in range(1, 7):
        mouse(view, "move", grab + tangent * s / 6)
        QApplication.processEvents()
    mouse(view, "release", grab + tangent)
    QApplication.processEvents()
    assert w.undo_stack.count() == 1
    assert "Turn goal 1 of left palm" in w.undo_stack.undoText()
    after_R = Rotation.from_quat(doc.goal().value).as_matrix()
    rel = Rotation.from_matrix(start_R.T @ after_R).as_rotvec()
    assert abs(rel[1]) > np.radians(5)  # turned about its own y ...
    np.testing.assert_allclose(rel[[0, 2]], 0.0, atol=1e-9)  # ... and about nothing else
    wait_solved(qtbot, w)
    # the hand follows: met at the hold's frame (within 0.01 degrees)
    assert doc.errors[doc.frame, palm] < 0.01
    w.menus.undo_action.trigger()
    assert doc.cset == before
    w.menus.redo_action.trigger()
    np.testing.assert_allclose(Rotation.from_quat(doc.goal().value).as_matrix(), after_R)
    wait_solved(qtbot, w)


# ---------------------------------------------------------------------- aim and balance drawn
def test_aim_axis_and_target_and_the_centre_of_mass_on_the_floor_are_drawn(v2_window):
    w = v2_window
    doc = w.doc
    w.view_link.refresh_view()
    st = scene.view_state(doc)
    (aim,) = st.aims
    head = joint(w, "head")
    np.testing.assert_allclose(aim.origin, doc.edited_pose_at(doc.frame).p_world[0, head])
    look = [m for m in st.markers if doc.cset.constraints[m.constraint].constrain == "aim"]
    assert len(look) == 1
    # the axis line ends on the target when the aim is met (it is, at P3 with nothing else)
    k = aim.constraint
    if doc.errors[doc.frame, k] < 0.01:
        np.testing.assert_allclose(aim.origin + aim.axis * aim.length, look[0].position, atol=1e-3)
    segs = w.view._v2.aim_segments
    assert len(segs) == 2
    # the centre of mass: a marker and its ground projection on the floor
    (com,) = st.centres_of_mass
    bc = doc.bound.constraints[com.constraint]
    from solver.sets.goals import effector_trajectory

    np.testing.assert_allclose(
        com.position, effector_trajectory(bc, doc.edited_pose_at(doc.frame))[0]
    )
    ground = w.view._v2.ground_points
    assert len(ground) == 1
    np.testing.assert_allclose(ground[0][2], w.view.floor_level, atol=1e-4)  # display z: up
    shown = w.view._to_clip(ground[0].astype(float))
    np.testing.assert_allclose(shown[[0, 2]], com.position[[0, 2]], atol=1e-3)  # under it
    # activity colours: the palm's effector ring is red at its hold, the feet green
    palm = [c.name for c in doc.cset.constraints].index("left palm")
    assert st.effector_activity[palm] == 1.0 and st.effector_activity[0] == 0.0
    # timeline rows for the orientation and aim goals
    labels = [c.name for c in doc.cset.constraints]
    rows = w.timeline.row_order()
    assert (labels.index("left palm"), 0) in rows and (labels.index("look"), 0) in rows


def test_a_balance_goal_is_drawn_on_the_floor(v2_window, qtbot):
    w = v2_window
    doc = w.doc
    k = [c.name for c in doc.cset.constraints].index("balance")
    doc.select(constraint=k)
    w.actions.add_goal(k, "position")
    w.view_link.refresh_view()
    markers = [m for m in w.view._markers if m.constraint == k]
    assert len(markers) == 1
    floor = w.view._to_display(markers[0].position)[0, 2]
    assert abs(floor - w.view.floor_level) < 1e-6
    wait_solved(qtbot, w)


# ---------------------------------------------------------------------- the same as apply
def test_the_editors_clip_is_defmove_applys_for_a_v2_set(v2_window, clip_path, tmp_path):
    w = v2_window
    out = tmp_path / "again.json"
    assert w.files.save_set_to(out)
    cset = load_constraint_set(out)
    assert cset == round_timings(w.doc.cset)
    original = read_bvh(clip_path)
    result = edit_clip(original, bind_constraint_set(cset, original))
    np.testing.assert_allclose(w.doc.edited_channels, result.clip.channels, atol=1e-9)
    np.testing.assert_allclose(w.doc.errors, result.errors, atol=1e-9, equal_nan=True)


def test_the_editor_on_the_v2_demo_gives_defmove_applys_clip(make_window, qtbot):
    """The bundled second demo (feet and balance at P1, the palm flat and the wrist height at
    P2, the head looking at the hand at P3), opened as the animator opens it."""
    from defmove_resources import resource_path

    w = make_window()
    clip_file, set_file = resource_path("demo_dance.bvh"), resource_path("demo_v2.json")
    assert w.files.load(clip_file, set_file), w.errors_shown
    qtbot.waitUntil(lambda: not w.solver.busy and not w.doc.pending.any(), timeout=120_000)
    original = read_bvh(clip_file)
    result = edit_clip(original, bind_constraint_set(load_constraint_set(set_file), original))
    np.testing.assert_allclose(w.doc.edited_channels, result.clip.channels, atol=1e-9)
    # every kind is drawn on a frame of the hold: the gizmo, the aim, the centre of mass
    w.doc.set_frame(372)
    names = [c.name for c in w.doc.cset.constraints]
    w.doc.select(constraint=names.index("left palm flat"), goal=0)
    st = scene.view_state(w.doc)
    assert st.gizmo is not None and len(st.aims) == 1 and len(st.centres_of_mass) == 1
    palm = names.index("left palm flat")
    assert result.errors[372, palm] < 0.01  # degrees: the palm is flat
    assert "°" in w.error_plot.show_hover(w.doc.time)


def test_escape_puts_a_ring_drag_back_and_rotation_goals_share_their_frame(v2_window, qtbot):
    from tests.gui.conftest import press_escape, start_drag

    w = v2_window
    doc = w.doc
    palm = select_palm_goal(w)
    before = doc.cset
    rings = w.view.gizmo_rings
    px = w.view.project_clip_points(rings[2])
    others = np.concatenate([w.view.project_clip_points(r) for r in rings[:2]])
    i = farthest_from(px, others)
    step = px[(i + 1) % (len(px) - 1)] - px[i]
    start_drag(w.view, px[i], 8.0 * step / np.linalg.norm(step))
    assert doc.cset != before  # shown live
    press_escape(qtbot, w, w.view)
    assert doc.cset == before and w.undo_stack.count() == 0
    mouse(w.view, "release", px[i])
    assert w.undo_stack.count() == 0
    # a second goal joins the first one's frame; a new frame moves both, targets kept
    w.actions.add_goal(palm, "turn")
    assert [g.frame for g in doc.cset.constraints[palm].goals] == ["world", "world"]
    targets = [w.actions._rotation_world(palm, g) for g in range(2)]
    w.actions.set_goal_frame(palm, 1, "chest")
    assert [g.frame for g in doc.cset.constraints[palm].goals] == ["chest", "chest"]
    for g in range(2):
        np.testing.assert_allclose(w.actions._rotation_world(palm, g), targets[g], atol=1e-9)
    # Ctrl+G on the aim adds a point to look at ahead of its axis: nothing moves yet
    look = [c.name for c in doc.cset.constraints].index("look")
    doc.select(constraint=look)
    w.menus.add_goal_action.trigger()
    goal = doc.goal()
    assert goal.kind == "position" and doc.selection.constraint == look
    st = scene.view_state(doc)
    marker = next(m for m in st.markers if (m.constraint, m.goal) == (look, 1))
    (aim,) = st.aims
    d = marker.position - aim.origin
    np.testing.assert_allclose(d / np.linalg.norm(d), aim.axis, atol=1e-9)
    wait_solved(qtbot, w)


def test_the_edit_menu_adds_each_kind_with_its_shortcut(window, qtbot):
    from PySide6.QtTest import QTest

    w = window
    m = w.menus
    edit_texts = [a.text() for a in w.menuBar().actions()[1].menu().actions()]
    assert m.add_orientation_action.text() in edit_texts
    assert m.add_com_action.text() in edit_texts
    buttons = w.panel.constraint.add_buttons.buttons  # the menu tells what the buttons tell
    assert m.add_aim_action.toolTip() == buttons["aim"].toolTip()
    assert "on the selected joint" not in m.add_com_action.toolTip()
    assert m.add_orientation_action.toolTip().startswith("Add an orientation constraint")
    n = len(w.doc.cset.constraints)
    w.doc.select(joint=-1)
    m.add_aim_action.trigger()  # no joint: refused, told
    assert len(w.doc.cset.constraints) == n
    m.add_com_action.trigger()  # the centre of mass needs none
    assert w.doc.constraint().is_centre_of_mass
    w.doc.select(joint=joint(w, "lHand"))
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)
    QTest.keyClick(
        w.view, Qt.Key.Key_O, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.AltModifier
    )
    assert w.doc.constraint().constrain == "orientation"
    assert len(w.doc.cset.constraints) == n + 2
    wait_solved(qtbot, w)


def test_issue_10_done_when_palm_look_at_and_balance_added_saved_and_applied(
    window, qtbot, tmp_path, clip_path
):
    """The issue's "done when": on the arm edit, a new user adds a palm orientation goal, a
    head look-at and a balance constraint, sees it re-solve, saves, and `defmove apply`
    reproduces the editor's clip from the file."""
    w = window
    doc = w.doc
    doc.set_frame(doc.n_frames // 2)
    # the palm: the right hand's orientation, its goal turned 30 degrees in the inspector
    hand = joint(w, "rHand")
    doc.select(joint=hand)
    click(qtbot, w.panel.constraint.add_buttons.buttons["orientation"])
    click(qtbot, w.panel.goals.add_position_button)
    field = w.panel.goals.rotation_field
    field.boxes[0].setValue(field.angles()[0] + 30.0)
    # the look-at: the head aims at a point it is given ahead of it, then moved in the view
    doc.select(joint=joint(w, "head"))
    click(qtbot, w.panel.constraint.add_buttons.buttons["aim"])
    w.menus.add_goal_action.trigger()
    k, g = doc.selection.constraint, doc.selection.goal
    target = scene.goal_world(doc, k, g) + np.array([10.0, -5.0, 0.0])
    w.actions.set_goal_value(k, g, target / doc.set_to_clip)
    # the balance
    click(qtbot, w.panel.constraint.add_buttons.buttons["centre of mass"])
    wait_solved(qtbot, w)
    names = [c.name for c in doc.cset.constraints]
    assert names[2:] == ["rHand orientation", "head aim", "centre of mass"]
    assert not np.allclose(doc.edited_channels, doc.clip.channels)
    out = tmp_path / "with_v2.json"
    assert w.files.save_set_to(out)
    assert json.loads(out.read_text())["version"] == 2
    original = read_bvh(clip_path)
    result = edit_clip(original, bind_constraint_set(load_constraint_set(out), original))
    np.testing.assert_allclose(doc.edited_channels, result.clip.channels, atol=1e-9)


def test_hovering_a_ring_brightens_it_and_the_centre_of_mass_paths_are_drawn(v2_window, qtbot):
    from solver.sets.goals import effector_trajectory

    w = v2_window
    doc = w.doc
    select_palm_goal(w)
    rings = w.view.gizmo_rings
    px = w.view.project_clip_points(rings[0])
    others = np.concatenate([w.view.project_clip_points(r) for r in rings[1:]])
    i = farthest_from(px, others)
    mouse(w.view, "move", px[i], buttons=Qt.MouseButton.NoButton)
    assert w.view._gizmo_hover == 0
    colours = w.view._gizmo.item.color
    assert colours[0, 3] == 1.0 and colours[-1, 3] < 1.0  # ring x opaque, the others not
    # the balance selected: the centre of mass's original and edited paths over the clip
    k = [c.name for c in doc.cset.constraints].index("balance")
    doc.select(constraint=k)
    bc = doc.bound.constraints[k]
    expected = effector_trajectory(bc, doc.original_pose)
    shown = w.view._to_display(expected).astype(np.float32)
    qtbot.waitUntil(
        lambda: (
            len(w.view._layers._original) == doc.n_frames
            and np.allclose(w.view._layers._original, shown, atol=1e-3)
        ),
        timeout=5000,
    )


def test_a_plane_goal_is_drawn_by_its_effector_and_a_drag_keeps_its_meaning(window, qtbot):
    w = window
    doc = w.doc
    doc.set_frame(doc.n_frames // 2)
    w.actions.set_constraint(1, "Constrain", constrain="plane", direction=(0.0, 1.0, 0.0))
    wait_solved(qtbot, w)
    w.view_link.refresh_view()
    (m,) = [m for m in w.view._markers if m.constraint == 1]
    goal = scene.goal_world(doc, 1, 0)
    eff = scene.view_state(doc).effectors[1]
    np.testing.assert_allclose(m.position[[0, 2]], eff[[0, 2]])  # beside the wrist
    assert m.position[1] == pytest.approx(goal[1])  # at the goal's height
    # dragging the drawn marker to where it is drawn changes nothing that counts
    w.actions.begin_live("drag")
    w.actions.live_goal_world(1, 0, m.position)
    w.actions.end_live()
    assert scene.goal_world(doc, 1, 0)[1] == pytest.approx(goal[1])
    wait_solved(qtbot, w)
