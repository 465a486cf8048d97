"""First-edit defaults in the window (issue 8, item 3): the "Hold both feet" offer (one click,
one undo step), a new constraint recruiting its limb as the inspector shows, and the warning for
a goal framed in its own chain."""

from __future__ import annotations

from defmove_gui.notices import FEET_KEY
from tests.gui.conftest import wait_solved


def test_hold_both_feet_is_offered_and_one_undo_step(make_window, qtbot, clip_path):
    w = make_window()
    assert w.files.load(clip_path)  # no set
    offer = w.notices.bar.get(FEET_KEY)
    assert offer is not None and w.notices.bar.isVisible()
    (button,) = offer.buttons
    assert button.text() == "Hold both feet"
    button.click()
    cs = w.doc.cset.constraints
    assert [c.name for c in cs] == ["hold left foot", "hold right foot"]
    assert [c.effector for c in cs] == ["lFoot", "rFoot"]
    assert all(c.priority == 1 and c.goals == () and c.recruit == 2 for c in cs)
    bound = w.doc.bound.constraints
    names = w.doc.clip.skeleton.names
    assert {names[j] for j in bound[0].recruit_joints} == {"lShin", "lThigh"}  # knee and hip
    assert w.undo_stack.count() == 1 and w.dirty
    assert w.notices.bar.get(FEET_KEY) is None
    wait_solved(qtbot, w)
    w.menus.undo_action.trigger()
    assert w.doc.cset.constraints == ()
    assert w.notices.bar.get(FEET_KEY) is not None  # offered again on the empty set
    assert not w.dirty
    # the same from the Edit menu
    edit = next(a.menu() for a in w.menuBar().actions() if a.text() == "&Edit")
    action = next(a for a in edit.actions() if a.text() == "Hold both feet")
    assert action is w.notices.hold_feet_action and action.isEnabled()
    action.trigger()
    assert len(w.doc.cset.constraints) == 2 and w.undo_stack.count() == 1
    assert not action.isEnabled() and w.notices.bar.get(FEET_KEY) is None


def test_no_offer_once_a_set_has_constraints(window):
    assert window.notices.bar.get(FEET_KEY) is None
    assert not window.actions.hold_both_feet()


def test_new_constraint_recruits_its_limb_shown_and_changeable(make_window, qtbot, clip_path):
    w = make_window()
    assert w.files.load(clip_path)
    names = w.doc.clip.skeleton.names
    w.doc.select(joint=names.index("rForeArm"))
    w.menus.add_constraint_action.trigger()
    c = w.doc.constraint()
    assert c.effector == "rForeArm" and c.recruit == 2
    inspector = w.panel.constraint
    assert inspector.recruit_combo.currentText() == "N nearest joints"
    assert inspector.recruit_spin.value() == 2
    note = inspector.recruit_note.text()
    assert "rCollar" in note and "rShldr" in note and "the right arm up to rCollar" in note
    # the head: up to the root
    w.doc.select(joint=names.index("head"))
    w.menus.add_constraint_action.trigger()
    assert w.doc.constraint().recruit == "root"
    assert inspector.recruit_combo.currentText() == "up to the root"
    # changeable as before: the elbow's constraint back to the root
    w.doc.select(constraint=0)
    inspector.recruit_combo.setCurrentIndex(0)
    inspector.recruit_combo.activated.emit(0)
    assert w.doc.cset.constraints[0].recruit == "root"
    assert "the right arm" not in inspector.recruit_note.text()
    assert w.undo_stack.count() == 3


def test_goal_framed_in_its_own_chain_warns(make_window, qtbot, clip_path):
    w = make_window()
    assert w.files.load(clip_path)
    names = w.doc.clip.skeleton.names
    w.doc.select(joint=names.index("rHand"))
    w.menus.add_constraint_action.trigger()  # recruits rForeArm, rShldr, rCollar
    w.menus.add_goal_action.trigger()
    inspector = w.panel.constraint
    assert not inspector.frame_warning.isVisibleTo(inspector)
    w.actions.set_goal_frame(0, 0, "rShldr")
    assert inspector.frame_warning.isVisibleTo(inspector)
    assert "goal 1 is measured in rShldr" in inspector.frame_warning.text()
    w.actions.set_goal_frame(0, 0, "chest")  # outside the arm: fine
    assert not inspector.frame_warning.isVisibleTo(inspector)
    w.actions.set_goal_frame(0, 0, "r_elbow")  # an H-Anim name of a recruited joint
    assert "rForeArm" in inspector.frame_warning.text()
    w.actions.set_goal_frame(0, 0, "world")
    assert not inspector.frame_warning.isVisibleTo(inspector)
