"""The clip's up axis and units in the editor (issue 8, item 1): the status bar's menu and the
View menu's, what a choice does to the view, that it is remembered per clip file and that it is
what `defmove apply --up` does; detection warnings in the bar over the view."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from defmove_gui.clip_orientation import MENU_TITLE, command_line_options
from defmove_gui.settings import Settings
from solver.files.bvh import read_bvh
from solver.kinematics import forward_kinematics
from solver.names.hanim import resolve_joint
from tests.conftest import TEST_DATA, write_set_document
from tests.gui.conftest import short_dance, wait_solved
from tests.solver.test_contract_cli import DEFMOVE


def head_above_feet(w) -> float:
    """Display-frame height of the head above the ankles on the current frame (as drawn)."""
    doc = w.doc
    names = list(doc.clip.skeleton.names)
    pose = doc.edited_pose_at(doc.frame).p_world[0]
    head, left, right = (resolve_joint(names, n) for n in ("skullbase", "l_ankle", "r_ankle"))
    d = w.view._to_display(pose[[head, left, right]])
    return float(d[0, 2] - d[1:, 2].mean())


def menu_action(menu, text: str):
    return next(a for a in menu.actions() if a.text() == text)


def test_status_bar_menu_turns_the_clip_and_is_remembered(make_window, qtbot, clip_path, settings):
    w = make_window()
    assert w.files.load(clip_path)
    button = w.status.units_label
    assert button.text() == "cm · y-up"
    menu = button.menu()
    assert menu is w.orientation.menu
    texts = [a.text() for a in menu.actions() if not a.isSeparator()]
    for wanted in ("+X up", "−X up", "+Y up", "−Y up", "+Z up", "−Z up"):
        assert wanted in texts
    for wanted in ("metres (m)", "centimetres (cm)", "millimetres (mm)", "inches (in)"):
        assert wanted in texts
    assert "CMU units (≈ 5.6 cm)" in texts
    assert menu_action(menu, "Detected (+Y up)").isChecked()
    upright = head_above_feet(w)
    assert upright > 100  # cm, the dancer standing

    menu_action(menu, "−Y up").trigger()
    assert button.text() == "cm · -y-up"
    assert abs(head_above_feet(w) + upright) < 1e-6  # turned over: the same figure, head down
    assert menu_action(menu, "−Y up").isChecked()
    assert menu_action(menu, "Detected (+Y up)").isEnabled()  # still says what was detected
    assert settings.clip_orientation(str(clip_path)) == (None, "-y")
    menu_action(menu, "inches (in)").trigger()
    assert button.text() == "in · -y-up"
    assert settings.clip_orientation(str(clip_path)) == ("in", "-y")

    # The View menu holds the same menu.
    view_menu = next(a.menu() for a in w.menuBar().actions() if a.text() == "&View")
    sub = next(a for a in view_menu.actions() if a.text() == MENU_TITLE)
    assert sub.menu() is menu

    # Another window (a later run) opens this clip the way it was chosen, other clips detected.
    w2 = make_window()
    assert w2.files.load(clip_path)
    assert w2.status.units_label.text() == "in · -y-up"
    assert w2.doc.units().up == "-y" and head_above_feet(w2) < -100
    other = short_dance(clip_path.parent / "other.bvh", first=300, count=10)
    assert w2.files.open_clip(other)
    assert w2.status.units_label.text() == "cm · y-up"
    # Detected again: the choice is forgotten.
    assert w2.files.open_clip(clip_path)
    w2.orientation.up_actions["auto"].trigger()
    w2.orientation.unit_actions["auto"].trigger()
    assert w2.status.units_label.text() == "cm · y-up"
    assert Settings(settings.q.fileName()).clip_orientation(str(clip_path)) == (None, None)


def test_the_choice_reaches_apply_as_up(make_window, qtbot, clip_path, tmp_path):
    """A set in metres: the clip's unit decides its size. Chosen up z, the dancer is measured
    front to back and judged in other units; the editor's export is then byte for byte what
    `defmove apply --up=z` writes."""
    clip = read_bvh(clip_path)
    names = clip.skeleton.names
    p = forward_kinematics(clip.skeleton, clip.channels).p_world
    T = clip.duration
    lift = {"kind": "offset", "offset": [0.0, 0.08, 0.0], "timing": [0.1 * T, 0.3 * T, 0.7 * T, T]}
    wrist = names[resolve_joint(names, "r_wrist")]
    cset = write_set_document(
        tmp_path / "lift.json",
        units="m",
        constraints=[
            {"name": "lift", "effector": wrist, "priority": 1, "recruit": 3, "goals": [lift]}
        ],
    )
    assert np.isfinite(p).all()
    w = make_window()
    assert w.files.load(clip_path, cset)
    detected = w.doc.set_to_clip
    menu_action(w.orientation.menu, "+Z up").trigger()
    assert w.doc.clip_up_choice == "z"
    assert w.doc.set_to_clip != detected  # the unit changed with the up axis
    wait_solved(qtbot, w)
    out = tmp_path / "editor.bvh"
    w.files.export_clip(out)
    qtbot.waitUntil(out.exists, timeout=30_000)
    options = command_line_options(w.doc.clip_units_choice, w.doc.clip_up_choice)
    assert options == ["--up=z"]
    cli_out = tmp_path / "cli.bvh"
    run = subprocess.run(
        [str(DEFMOVE), "apply", str(clip_path), str(cset), "-o", str(cli_out), *options],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    assert out.read_bytes() == cli_out.read_bytes()
    detected_out = tmp_path / "detected.bvh"
    run = subprocess.run(
        [str(DEFMOVE), "apply", str(clip_path), str(cset), "-o", str(detected_out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0 and detected_out.read_bytes() != out.read_bytes()


def test_detection_warnings_show_in_a_dismissable_bar(make_window, qtbot, clip_path, tmp_path):
    # A rows-count mismatch (the reader's warning) on the real dancer ...
    text = clip_path.read_text().replace("Frames: 48", "Frames: 47")
    short = tmp_path / "short count.bvh"
    short.write_text(text)
    w = make_window()
    assert w.files.load(short)
    bar = w.notices.bar
    assert bar.isVisible()
    warnings = [t for t in bar.texts() if "Frames" in t]
    assert len(warnings) == 1 and warnings[0].startswith("short count.bvh: ")
    # right above the view, as wide as it (the view is a native window: nothing can lie on it)
    assert bar.geometry().top() == 0 and bar.width() == w.view.width()
    qtbot.waitUntil(lambda: bar.geometry().bottom() < w.view.widget.geometry().top())
    notice = next(n for n in bar.notices if "Frames" in n.text)
    (fix,) = notice.buttons  # opens the up axis and units menu, where the fix is
    assert fix.text() == "Up axis and units…"
    fix.click()
    qtbot.waitUntil(w.orientation.menu.isVisible, timeout=2000)
    w.orientation.menu.hide()
    notice.close_button.click()
    assert not any("Frames" in t for t in bar.texts())
    # ... and a figure no unit makes human-sized: "assumed metres" in the bar
    giant = TEST_DATA / "orientation" / "root_offset_far_yup.bvh"
    scaled = tmp_path / "giant.bvh"
    clip = read_bvh(giant)
    from solver.files.bvh import write_bvh
    from solver.skeleton import Joint, Skeleton

    joints = [
        Joint(j.name, j.parent, tuple(50 * v for v in j.offset), j.channels,
              tuple(tuple(50 * v for v in s) for s in j.end_sites))
        for j in clip.skeleton.joints
    ]  # fmt: skip
    channels = np.array(clip.channels)
    cols = clip.skeleton.position_columns[clip.skeleton.position_columns >= 0]
    channels[:, cols] *= 50
    write_bvh(type(clip)(Skeleton(joints), channels, clip.frame_time), scaled)
    assert w.files.open_clip(scaled)
    assert any("giant.bvh" in t and "assumed metres" in t for t in bar.texts())
    assert not any("Frames" in t for t in bar.texts())  # the last clip's warnings are gone
    assert w.status.units_label.text() == "m · y-up"


def test_no_warning_bar_on_a_clean_clip_with_a_set(window):
    assert window.notices.bar.texts() == []
    assert not window.notices.bar.isVisible()


def test_unsaved_prompt_never_for_a_bad_set(window, monkeypatch, tmp_path):
    asked = []
    monkeypatch.setattr(window.files, "ask_unsaved", lambda doing: asked.append(doing))
    window.actions.set_priority(0, 3)
    assert window.dirty
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert not window.files.open_set(bad)
    assert asked == [] and window.errors_shown
    assert not window.files.open_clip(TEST_DATA / "bad_binary.bvh")
    assert asked == []
    assert Path(window.doc.clip_path).name == "short_dance.bvh"
    good = tmp_path / "good.json"
    good.write_text('{"format": "defmove.constraints", "version": 1, "constraints": []}')
    window.files.open_set(good)  # fits: now the question is asked (answered None: not saved)
    assert asked == ["loading another constraint set"]
