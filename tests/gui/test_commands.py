"""Commands and edit actions without Qt: do/undo, merging, drags as one step, goal geometry."""

from __future__ import annotations

import numpy as np
import pytest

from defmove_gui import commands as cmd
from defmove_gui import scene
from defmove_gui.actions import EditActions
from defmove_gui.document import Document
from solver.files.bvh import read_bvh
from solver.kinematics import point_in_joint
from tests.gui.conftest import arm_set


@pytest.fixture
def doc(clip_path):
    d = Document()
    d.load(read_bvh(clip_path), arm_set(clip_path))
    return d


@pytest.fixture
def history():
    return cmd.History()


@pytest.fixture
def actions(doc, history):
    return EditActions(doc, history.push)


def test_ordered_timing_stops_a_handle_at_its_neighbours():
    assert cmd.ordered_timing((0.1, 0.5, 0.3, 0.9), moved=1) == (0.1, 0.3, 0.3, 0.9)
    assert cmd.ordered_timing((0.4, 0.2, 0.3, 0.9), moved=0) == (0.2, 0.2, 0.3, 0.9)
    assert cmd.ordered_timing((0.1, 0.2, 0.3, 0.0), moved=3) == (0.1, 0.2, 0.3, 0.3)
    assert cmd.ordered_timing((0.3, 0.1, 0.2, 0.0)) == (0.0, 0.1, 0.2, 0.3)


def test_unique_names():
    cset, _ = cmd.add_constraint_edit(cmd.ConstraintSet(), "rHand")
    cset, _ = cmd.add_constraint_edit(cset, "rHand")
    cset, _ = cmd.add_constraint_edit(cset, "rHand")
    assert [c.name for c in cset.constraints] == ["rHand", "rHand 2", "rHand 3"]
    assert [c.priority for c in cset.constraints] == [1, 2, 3]


def test_each_edit_undoes_and_redoes_exactly(doc, actions, history):
    original = doc.cset
    actions.add_constraint(doc.clip.skeleton.names.index("lHand"))
    assert [c.name for c in doc.cset.constraints][-1] == "lHand"
    assert doc.selection.constraint == 2 and doc.cset.constraints[2].priority == 3
    after_add = doc.cset
    actions.set_priority(2, 1)
    g = actions.add_goal(2)
    actions.set_goal_timing(2, g, (0.0, 0.05, 0.1, 0.2))
    final = doc.cset
    assert final.constraints[2].priority == 1
    assert final.constraints[2].goals[g].timing == (0.0, 0.05, 0.1, 0.2)
    labels = [c.label for c in history.commands]
    assert labels[0] == "Add constraint on lHand" and labels[1].startswith("Priority 1")
    for _ in range(4):
        history.undo()
    assert doc.cset == original
    history.redo()
    assert doc.cset == after_add
    for _ in range(3):
        history.redo()
    assert doc.cset == final


def test_repeated_changes_of_one_field_merge_into_one_step(doc, actions, history):
    for p in (3, 4, 5):
        actions.set_priority(0, p)
    assert len(history.commands) == 1 and doc.cset.constraints[0].priority == 5
    history.undo()
    assert doc.cset.constraints[0].priority == 1


def test_a_live_drag_is_one_command(doc, actions, history):
    before = doc.cset
    actions.begin_live("Move goal")
    start = scene.goal_world(doc, 1, 0)
    for step in range(1, 6):
        actions.live_goal_world(1, 0, start + np.array([0.0, 2.0 * step, 0.0]))
    assert len(history.commands) == 0  # nothing pushed while dragging
    actions.end_live()
    assert len(history.commands) == 1 and history.commands[0].label == "Move goal"
    np.testing.assert_allclose(scene.goal_world(doc, 1, 0), start + np.array([0.0, 10.0, 0.0]))
    history.undo()
    assert doc.cset == before
    history.redo()
    np.testing.assert_allclose(scene.goal_world(doc, 1, 0), start + np.array([0.0, 10.0, 0.0]))


def test_a_new_position_goal_starts_at_the_effector_and_is_on_at_the_current_frame(doc, actions):
    doc.set_frame(20)
    g = actions.add_goal(0)
    goal = doc.cset.constraints[0].goals[g]
    p = scene.effector_point(doc, 0, doc.edited_pose_at(20))[0]
    np.testing.assert_allclose(goal.value, p)
    t0, t1, t2, t3 = goal.timing
    assert t1 <= doc.time <= t2 and t0 <= t1 and t2 <= t3
    assert doc.selection.goal == g


@pytest.mark.parametrize("kind", ["position", "offset"])
@pytest.mark.parametrize("frame", ["world", "rShldr", "chest"])
def test_goal_world_and_value_for_world_are_inverse(doc, actions, kind, frame):
    doc.set_frame(13)
    # make the edited pose differ from the original, as after a solve
    doc.edited_channels[:, 3:] += 7.0
    g = actions.add_goal(1, kind, frame)
    target = scene.goal_world(doc, 1, g) + np.array([3.0, -2.0, 5.0])
    value = scene.goal_value_for_world(doc, 1, g, target)
    actions.set_goal_value(1, g, value)
    np.testing.assert_allclose(scene.goal_world(doc, 1, g), target, atol=1e-9)


def test_changing_a_goal_frame_keeps_it_in_place(doc, actions):
    doc.set_frame(30)
    doc.edited_channels[:, 3:] += 4.0
    before = scene.goal_world(doc, 0, 0)
    actions.set_goal_frame(0, 0, "chest")
    assert doc.cset.constraints[0].goals[0].frame == "chest"
    np.testing.assert_allclose(scene.goal_world(doc, 0, 0), before, atol=1e-9)


def test_view_state_colours_and_places_what_the_solver_sees(doc):
    mid = doc.n_frames // 2
    doc.set_frame(mid)
    st = scene.view_state(doc)
    assert st.pose.shape == (doc.clip.skeleton.n_joints, 3)
    assert [(m.constraint, m.goal) for m in st.markers] == [(0, 0), (1, 0)]
    assert all(m.activity == 1.0 for m in st.markers)  # mid-clip is inside the plateau
    np.testing.assert_allclose(st.markers[0].position, doc.cset.constraints[0].goals[0].value)
    names = doc.clip.skeleton.names
    np.testing.assert_allclose(st.effectors[1], st.pose[names.index("rHand")])
    # fully on, world position goals: the instantaneous goal is the target
    np.testing.assert_allclose(st.instantaneous[1], doc.cset.constraints[1].goals[0].value)
    doc.set_frame(0)
    st0 = scene.view_state(doc)
    assert all(m.activity == 0.0 for m in st0.markers) and len(st0.instantaneous) == 0


def test_remove_and_duplicate(doc, actions, history):
    new = actions.duplicate_constraint(0)
    assert new == 1 and doc.cset.constraints[1].name == "right elbow copy"
    assert doc.cset.constraints[1].goals == doc.cset.constraints[0].goals
    actions.remove_constraint(1)
    actions.remove_goal(1, 0)
    assert doc.cset.constraints[1].goals == ()
    history.undo()
    history.undo()
    assert doc.cset.constraints[1].name == "right elbow copy"


def test_effector_point_is_the_offset_point_of_its_joint(doc, actions):
    actions.set_constraint(1, "Offset", offset=(0.0, 5.0, 0.0))
    pose = doc.edited_pose_at(3)
    j = doc.clip.skeleton.names.index("rHand")
    np.testing.assert_allclose(
        scene.effector_point(doc, 1, pose), point_in_joint(pose, j, np.array([0.0, 5.0, 0.0]))
    )


@pytest.mark.parametrize("frame", ["world", "chest"])
def test_switching_a_goal_kind_keeps_it_in_place(doc, actions, history, frame):
    doc.set_frame(25)
    doc.edited_channels[:, 3:] += 3.0
    g = actions.add_goal(1, "position", frame)
    actions.set_goal_value(1, g, np.array(doc.cset.constraints[1].goals[g].value) + 4.0)
    before = scene.goal_world(doc, 1, g)
    actions.set_goal_kind(1, g, "offset")
    assert doc.cset.constraints[1].goals[g].kind == "offset"
    np.testing.assert_allclose(scene.goal_world(doc, 1, g), before, atol=1e-9)
    actions.set_goal_kind(1, g, "position")
    np.testing.assert_allclose(scene.goal_world(doc, 1, g), before, atol=1e-9)
    history.undo()
    assert doc.cset.constraints[1].goals[g].kind == "offset"
