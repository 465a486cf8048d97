"""What a double-click passes to `defmove-gui` (`Exec=defmove-gui %F`): a clip and a set in
either order, a lone `NAME.defmove.json` (opened on the clip it fits: beside it, a recent one, the
demo); the Save dialog's `*.defmove.json`; and `--smoke-test PNG`, run as a program."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from defmove_gui import app, file_actions
from defmove_gui.launch_files import set_stem, sort_files
from defmove_resources import resource_path
from solver.sets.io import save_constraint_set
from solver.sets.model import Constraint, ConstraintSet
from tests.gui.conftest import _quiet_close, arm_set, short_dance, wait_solved

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def started(qtbot, settings):
    def start(argv):
        w, ok = app.open_window(app.parse_args(argv), settings)
        qtbot.addWidget(w, before_close_func=_quiet_close)
        w.show()
        return w, ok

    return start


def test_the_files_are_sorted_by_kind_whatever_their_order():
    assert sort_files("a.bvh", "s.json") == ("a.bvh", "s.json")
    assert sort_files("s.defmove.json", "a.bvh") == ("a.bvh", "s.defmove.json")
    assert sort_files("s.defmove.json", None) == (None, "s.defmove.json")
    assert sort_files(None, None) == (None, None)
    assert set_stem("/x/walk.defmove.json") == "walk" and set_stem("walk.json") == "walk"


def test_a_lone_clip_opens_with_an_empty_set(started, qtbot, clip_path):
    w, ok = started([str(clip_path)])
    assert ok and w.doc.clip_path == str(clip_path) and w.doc.set_path is None
    assert w.doc.cset.constraints == () and w.errors_shown == []


def test_a_set_then_a_clip_opens_both(started, qtbot, clip_path, set_path):
    w, ok = started([str(set_path), str(clip_path)])
    assert ok and w.doc.clip_path == str(clip_path) and w.doc.set_path == str(set_path)
    wait_solved(qtbot, w)


def test_a_lone_set_opens_on_the_clip_beside_it(started, qtbot, tmp_path):
    folder = tmp_path / "shoot"
    folder.mkdir()
    clip = short_dance(folder / "take3.bvh")
    cset = folder / "take3.defmove.json"
    save_constraint_set(arm_set(clip), cset)
    w, ok = started([str(cset)])
    assert ok and w.errors_shown == []
    assert w.doc.clip_path == str(clip) and w.doc.set_path == str(cset)
    assert w.status.bar.currentMessage() == (
        "Opened take3.defmove.json on take3.bvh, the clip beside it"
    )
    wait_solved(qtbot, w)


def test_a_lone_set_opens_on_the_last_clip_it_fits(started, qtbot, settings, tmp_path):
    clip = short_dance(tmp_path / "dance.bvh")
    other = tmp_path / "other.bvh"  # a recent clip without the set's joints (it fails to bind)
    other.write_text(
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
        "Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 10 0\n }\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.0333\n0 0 0 0 0 0\n"
    )
    settings.add_recent_file(str(clip))
    settings.add_recent_file(str(other))  # the newest
    cset = tmp_path / "sets" / "arm.defmove.json"
    cset.parent.mkdir()
    save_constraint_set(arm_set(clip), cset)
    w, ok = started([str(cset)])
    assert ok and w.doc.clip_path == str(clip), w.errors_shown
    assert w.status.bar.currentMessage().endswith("on dance.bvh, the last clip it fits")
    wait_solved(qtbot, w)


def test_a_lone_set_for_the_demo_opens_on_the_demo(started, qtbot, tmp_path):
    cset = tmp_path / "copy.defmove.json"
    cset.write_bytes(resource_path("demo_constraints.json").read_bytes())
    w, ok = started([str(cset), "--no-play"])
    assert ok and w.doc.clip_path == str(resource_path("demo_dance.bvh"))
    assert w.doc.set_path == str(cset)


def test_a_lone_set_that_fits_no_clip_says_what_to_do(started, tmp_path):
    cset = tmp_path / "robot.defmove.json"
    save_constraint_set(ConstraintSet(constraints=(Constraint("claw", "gripper_tip", 1),)), cset)
    w, ok = started([str(cset)])
    assert not ok and w.doc.clip is None
    title, message = w.errors_shown[0]
    assert title == "No clip for this constraint set"
    assert str(cset) in message and "robot.bvh" in message and "Open a clip" in message


def test_a_lone_broken_set_names_the_file(started, tmp_path):
    cset = tmp_path / "broken.defmove.json"
    cset.write_text("{ not json")
    w, ok = started([str(cset)])
    assert not ok and w.doc.clip is None and str(cset) in w.errors_shown[0][1]


def test_save_offers_the_defmove_json_pattern(window, monkeypatch, tmp_path):
    asked = []

    def get(_parent, _title, start, filters, **_options):
        asked.append((start, filters))
        return (str(tmp_path / "mine"), "")  # typed without an extension

    monkeypatch.setattr(file_actions.QFileDialog, "getSaveFileName", get)
    window.doc.set_path = None  # a new set: the dialog proposes the clip's name
    assert window.files.save_set_as()
    start, filters = asked[0]
    assert start.endswith("short_dance.defmove.json")
    assert filters.split(";;")[0] == "DefMove constraint set (*.defmove.json)"
    assert window.doc.set_path == str(tmp_path / "mine.defmove.json")
    assert (tmp_path / "mine.defmove.json").is_file()


@pytest.mark.skipif(
    os.environ.get("QT_QPA_PLATFORM") != "xcb" or not os.environ.get("DISPLAY"),
    reason="the smoke test draws with OpenGL: needs Xvfb and the xcb platform",
)
def test_the_smoke_test_option_draws_and_saves_a_png(tmp_path, clip_path, set_path):
    png = tmp_path / "shot.png"
    env = {**os.environ, "PYTHONPATH": str(REPO), "HOME": str(tmp_path)}
    done = subprocess.run(
        [sys.executable, "-m", "defmove_gui.app", "--smoke-test", str(png), str(clip_path),
         str(set_path)],
        env=env, capture_output=True, text=True, timeout=300, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.startswith("smoke: ok: short_dance.bvh + arm_edit.json: 48 frames")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_smoke_test_fails_on_a_file_that_does_not_open(tmp_path):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT hip\n{\n")
    env = {**os.environ, "PYTHONPATH": str(REPO), "HOME": str(tmp_path)}
    env.setdefault("QT_QPA_PLATFORM", "offscreen")
    done = subprocess.run(
        [sys.executable, "-m", "defmove_gui.app", "--smoke-test", str(tmp_path / "x.png"),
         str(bad)],
        env=env, capture_output=True, text=True, timeout=300, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 1 and "smoke: FAIL: nothing opened" in done.stdout
    assert not (tmp_path / "x.png").exists()
