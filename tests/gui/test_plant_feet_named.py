"""Edit › Plant feet… on a clip whose feet H-Anim names do not find (issue 11, `--feet` in the
editor): the dialog opens asking for the joints, the Feet field re-detects live, the preview's
rows, OK as one undo step, the planted squares, and an unknown joint named in the dialog."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QRect, Qt

from defmove_gui.plant_feet import PlantFeetDialog
from defmove_gui.scene import foot_constraints, is_contact_constraint
from solver.contacts.detect import NoFootError, foot_points
from solver.files.bvh import read_bvh, write_bvh
from solver.kinematics import point_in_joint
from solver.sets.goals import activity
from solver.sets.io import load_constraint_set, save_constraint_set
from solver.sets.model import Constraint, Goal
from tests.conftest import SHARED_BVH
from tests.gui.conftest import wait_solved
from tests.gui.test_plant_feet import (
    lane_labels,
    lanes_of,
    open_dialog,
    undo_and_redo_the_plant,
    window_with_a_lift,
)

# The Bandai walk's feet renamed so that no H-Anim name finds them (Foot_L is l_talocrural).
RENAMED = {"Foot_": "Hoof_", "Toes_": "HoofTip_"}
FEET = ("Hoof_L", "HoofTip_L", "Hoof_R", "HoofTip_R")


def hoof_clip(path: Path) -> Path:
    """60 frames (2 s) of the Bandai walk with its feet renamed, written to `path`."""
    clip = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh")
    write_bvh(clip.with_channels(clip.channels[:60]), path)
    text = path.read_text()
    for a, b in RENAMED.items():
        text = text.replace(a, b)
    path.write_text(text)
    return path


@pytest.fixture
def hoof_window(make_window, tmp_path: Path, qtbot):
    """A window on the renamed walk with a one-constraint set (an offset goal on the hips)."""
    clip_path = hoof_clip(tmp_path / "hoof_walk.bvh")
    with pytest.raises(NoFootError):
        foot_points(read_bvh(clip_path).skeleton)  # H-Anim names find no foot here
    return window_with_a_lift(make_window, qtbot, clip_path, tmp_path)


def type_feet(qtbot, dialog: PlantFeetDialog, text: str) -> None:
    """Replace the Feet field's text by typing `text`, then press Enter."""
    edit = dialog.feet_edit
    edit.setFocus()
    edit.selectAll()
    qtbot.keyClick(edit, Qt.Key.Key_Backspace)
    qtbot.keyClicks(edit, text)
    qtbot.keyClick(edit, Qt.Key.Key_Return)


def check_rows(w, names) -> None:
    """One timeline row per named foot point (its contacts side by side), labelled with its
    contact count, beside the set's own goal."""
    lanes = lanes_of(w)
    assert all(len(lanes[n]) == 1 for n in names), lanes
    rows = {next(iter(lanes[n])) for n in names}
    assert len(rows) == len(names) and lanes["hips"].isdisjoint(rows)
    labels = lane_labels(w)
    assert len(labels) == len(names) + 1
    cs = {c.name: c for c in w.doc.cset.constraints}
    for n in names:
        count = len(cs[n].goals)
        assert f"{n} · P1 · {count} contact{'s' if count != 1 else ''}" in labels


def test_typed_feet_are_detected_previewed_and_planted_in_one_undo_step(hoof_window, qtbot):
    w = hoof_window
    start = w.doc.cset
    dialog = open_dialog(w)  # opens although no foot is found by H-Anim names
    assert dialog.detection is None and not dialog.ok_button.isEnabled()
    assert "l_talocrural" in dialog.summary.text()  # the names looked for
    assert dialog.focusWidget() is dialog.feet_edit
    assert w.doc.cset == start and len(w.timeline.rows) == 1
    type_feet(qtbot, dialog, "Hoof_L, HoofTip_L,Hoof_R , HoofTip_R")
    assert dialog.isVisible()  # the first Enter shows the contacts, it does not close
    d = dialog.detection
    assert d is not None and [p.joint_name for p in d.points] == list(FEET)
    assert dialog.ok_button.isEnabled()
    # The live preview: a row per foot point, a bar per contact, nothing on the undo stack.
    check_rows(w, FEET)
    found = len(d.contacts)
    assert found >= 4 and len(w.timeline.rows) == found + 1
    assert w.undo_stack.count() == 0
    assert all(f"{n}:" in dialog.summary.text() for n in FEET)
    levels = {c.name: c.priority for c in w.doc.cset.constraints}
    assert levels["hips"] == 2 and {levels[n] for n in FEET} == {1}
    # The thresholds still re-detect for the typed feet.
    dialog.height_spin.setValue(1000.0)
    dialog.speed_spin.setValue(100000.0)
    assert len(w.timeline.rows) == 4 + 1
    dialog.height_spin.setValue(0.03 * dialog.detection.size)
    dialog.speed_spin.setValue(0.5 * dialog.detection.size)
    assert len(w.timeline.rows) == found + 1
    # Fewer feet: the preview follows the field.
    type_feet(qtbot, dialog, "Hoof_L")
    assert {c.name for c in w.doc.cset.constraints} == {"hips", "Hoof_L"}
    type_feet(qtbot, dialog, ",".join(FEET))
    planted = w.doc.cset
    assert len(w.timeline.rows) == found + 1
    qtbot.keyClick(dialog.feet_edit, Qt.Key.Key_Return)  # Enter again, unchanged: OK
    assert not dialog.isVisible()
    assert w.undo_stack.count() == 1 and w.doc.cset == planted
    check_rows(w, FEET)
    undo_and_redo_the_plant(w, qtbot, start, planted)
    check_rows(w, FEET)
    wait_solved(qtbot, w)


def test_an_unknown_joint_is_named_in_the_dialog(hoof_window, qtbot):
    w = hoof_window
    start = w.doc.cset
    dialog = open_dialog(w)
    type_feet(qtbot, dialog, "Hoof_L, Paw_R")
    assert dialog.isVisible() and dialog.detection is None
    text = dialog.summary.text()
    assert "unknown joint 'Paw_R'" in text and text.startswith("Feet: ")
    assert not dialog.ok_button.isEnabled()
    assert w.doc.cset == start and len(w.timeline.rows) == 1
    qtbot.keyClick(dialog.feet_edit, Qt.Key.Key_Return)  # OK is off: Enter does not close
    assert dialog.isVisible() and w.undo_stack.count() == 0
    # The other refusals of --feet, in the same words.
    type_feet(qtbot, dialog, "Hoof_L, Hoof_L")
    assert "names a joint twice" in dialog.summary.text()
    type_feet(qtbot, dialog, " , ")
    assert "at least one joint name" in dialog.summary.text()
    # H-Anim names work for the joints they find (l_knee is LowerLeg_L), own names for the rest.
    type_feet(qtbot, dialog, "Hoof_L, l_knee")
    assert [p.joint_name for p in dialog.detection.points] == ["Hoof_L", "LowerLeg_L"]
    assert dialog.ok_button.isEnabled() and dialog.summary.text().startswith(
        f"{len(dialog.detection.contacts)} contacts"
    )
    # Emptied: back to the H-Anim lookup, which finds nothing on this clip.
    type_feet(qtbot, dialog, "")
    assert dialog.detection is None and "l_talocrural" in dialog.summary.text()
    assert w.doc.cset == start
    dialog.reject()
    assert w.doc.cset == start and w.undo_stack.count() == 0
    wait_solved(qtbot, w)


def test_the_lowest_joints_are_offered_and_one_click_plants_them(hoof_window, qtbot):
    """Where no foot is found the dialog names the clip's lowest joints (its feet, on this
    walk), and its link fills Feet with them; the dialog sits clear of the timeline."""
    w = hoof_window
    dialog = open_dialog(w)
    assert dialog.hint.isVisible() and all(n in dialog.hint.text() for n in FEET)
    rows = QRect(w.timeline.mapToGlobal(QPoint(0, 0)), w.timeline.size())
    assert not dialog.frameGeometry().intersects(rows)
    dialog.hint.linkActivated.emit("use")
    assert dialog.feet_edit.text() == ", ".join(FEET)
    assert dialog.detection is not None and not dialog.hint.isVisible()
    check_rows(w, FEET)
    dialog.accept()
    assert w.undo_stack.count() == 1
    wait_solved(qtbot, w)


def test_planted_squares_are_drawn_for_typed_feet(hoof_window, qtbot):
    w = hoof_window
    dialog = open_dialog(w)
    type_feet(qtbot, dialog, ",".join(FEET))
    dialog.accept()
    wait_solved(qtbot, w)
    layers, view, doc = w.view._layers, w.view, w.doc
    names = [c.name for c in doc.cset.constraints]
    assert sorted(foot_constraints(doc)) == sorted(names.index(n) for n in FEET)
    drawn = 0
    for f in range(doc.n_frames):
        doc.set_frame(f)
        w.view_link.refresh_view()
        t = np.array([f * doc.frame_time])
        active = [
            (names.index(n), max(float(activity(t, g.timing)[0]) for g in c.goals))
            for n, c in zip(names, doc.cset.constraints, strict=True)
            if n in FEET
        ]
        active = [(k, a) for k, a in active if a > 0]
        pos = np.asarray(layers.planted.pos).reshape(-1, 3)
        assert len(pos) == len(active), f
        if not active:
            continue
        edited = doc.edited_pose_at(f)
        want = [
            point_in_joint(
                edited, doc.bound.constraints[k].effector, doc.bound.constraints[k].offset
            )[0]
            for k, _a in active
        ]
        assert np.allclose(pos, view._to_display(np.array(want)), atol=1e-3)
        drawn += len(active)
    assert drawn > 0


def test_the_rows_survive_saving_and_opening_the_set_again(
    hoof_window, make_window, tmp_path: Path, qtbot
):
    """The rule is the constraints' own shape (docs/contacts.md), not the dialog's memory:
    the plant set saved and opened again on the clip has its rows and squares."""
    w = hoof_window
    dialog = open_dialog(w)
    type_feet(qtbot, dialog, ",".join(FEET))
    dialog.accept()
    wait_solved(qtbot, w)
    saved = tmp_path / "planted.json"
    save_constraint_set(w.doc.cset, saved)
    assert all(
        is_contact_constraint(c) == (c.name in FEET) for c in load_constraint_set(saved).constraints
    )
    w2 = make_window()
    assert w2.files.load(tmp_path / "hoof_walk.bvh", saved), w2.errors_shown
    wait_solved(qtbot, w2)
    check_rows(w2, FEET)


def test_what_counts_as_a_contact_constraint():
    plant = Goal("position", (0.0, 0.0, 0.0), (0.0, 0.1, 0.5, 0.6))
    free = Constraint("paw", "Hoof_L", 1, hold_when_inactive=False, goals=(plant, plant))
    assert is_contact_constraint(free)
    # Held between its goals (the demo's elbow), another goal kind or frame, no goal, the
    # centre of mass, a plane: ordinary constraints, one row per goal.
    offset = Goal("offset", (0.0, 1.0, 0.0), (0.0, 0.1, 0.5, 0.6))
    local = Goal("position", (0.0, 0.0, 0.0), (0.0, 0.1, 0.5, 0.6), frame="Hips")
    for c in (
        Constraint("elbow", "l_elbow", 1, goals=(plant,)),
        Constraint("paw", "Hoof_L", 1, hold_when_inactive=False, goals=(plant, offset)),
        Constraint("paw", "Hoof_L", 1, hold_when_inactive=False, goals=(local,)),
        Constraint("paw", "Hoof_L", 1, hold_when_inactive=False),
        Constraint("com", "centre_of_mass", 1, hold_when_inactive=False, goals=(plant,)),
        Constraint(
            "floor",
            "Hoof_L",
            1,
            constrain="plane",
            direction=(0.0, 1.0, 0.0),
            hold_when_inactive=False,
            goals=(plant,),
        ),
    ):
        assert not is_contact_constraint(c), c


@pytest.mark.parametrize(
    ("clip", "feet"),
    [
        (
            "bandai_walk_normal_001.bvh",
            ["Foot_L", "Toes_L", "Foot_R", "Toes_R"],
        ),  # root on the floor
        ("cmu_05_11_dance_pirouette.bvh", ["rFoot", "lFoot"]),  # no toe joint: not the shins
        ("mocapbank_19joints_crlf.bvh", ["LeftAnkle", "RightAnkle"]),  # nor the knees
        ("fair1_jumping_zup.bvh", ["RightFoot", "RightToeBase", "LeftFoot", "LeftToeBase"]),  # z up
    ],
)
def test_the_lowest_joints_offered_are_the_feet(clip, feet):
    from defmove_gui.plant_feet import lowest_joints
    from solver.files.units import clip_units

    c = read_bvh(SHARED_BVH / clip)
    units = clip_units(c)
    assert lowest_joints(c, units.up, units.height) == feet
