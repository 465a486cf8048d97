"""The Qt-free document: affected frames, stale solutions refused, events, selection."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from defmove_gui import commands as cmd
from defmove_gui.document import Document, Selection, active_frames, affected_frames
from solver.errors import ConstraintSetError
from solver.files.bvh import read_bvh
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.gui.conftest import arm_set

TIMES = np.arange(100) * 0.01  # 100 frames at 100 fps


def goal(t0, t1, t2, t3, value=(0.0, 0.0, 0.0)):
    return Goal("position", value, (t0, t1, t2, t3))


def two_constraints() -> ConstraintSet:
    return ConstraintSet(
        constraints=(
            Constraint("a", "j1", 1, goals=(goal(0.10, 0.15, 0.20, 0.25),)),
            Constraint("b", "j2", 2, goals=(goal(0.60, 0.65, 0.70, 0.75),)),
        )
    )


def frames(mask: np.ndarray) -> tuple[int, int]:
    idx = np.flatnonzero(mask)
    return int(idx[0]), int(idx[-1])


def test_a_goal_timing_change_affects_the_old_and_new_windows_only():
    before = two_constraints()
    after = cmd.goal_field_edit(before, 0, 0, timing=(0.30, 0.35, 0.40, 0.45))
    hit = affected_frames(before, after, TIMES)
    # old window 10..25 and new window 30..45; constraint b's frames are untouched
    assert hit[10:26].all() and hit[30:46].all()
    assert not hit[27:29].any() and not hit[50:].any() and not hit[:9].any()


def test_a_goal_value_change_affects_its_window():
    before = two_constraints()
    after = cmd.goal_field_edit(before, 1, 0, value=(1.0, 2.0, 3.0))
    assert frames(affected_frames(before, after, TIMES)) == (60, 75)


@pytest.mark.parametrize(
    "change",
    [
        lambda s: cmd.constraint_field_edit(s, 0, priority=5),
        lambda s: cmd.set_recruit_edit(s, 1, 2),
        lambda s: cmd.set_preserve_edit(s, False),
        lambda s: cmd.set_limits_edit(s, {"j1": {"Xrotation": (-10.0, 10.0)}}),
        lambda s: cmd.constraint_field_edit(s, 1, hold_when_inactive=False),
    ],
)
def test_a_constraint_or_set_change_affects_every_frame_with_a_goal_on(change):
    before = two_constraints()
    hit = affected_frames(before, change(before), TIMES)
    np.testing.assert_array_equal(hit, active_frames(before, TIMES))
    assert hit[10:26].all() and hit[60:76].all() and not hit[30:55].any()


def test_removing_a_constraint_affects_its_frames_and_the_others():
    before = two_constraints()
    after = cmd.remove_constraint_edit(before, 1)
    hit = affected_frames(before, after, TIMES)
    assert hit[10:26].all() and hit[60:76].all()


def test_the_first_goal_of_a_goal_less_constraint_is_a_global_change():
    # A constraint without goals holds its trajectory on every frame where others solve.
    base = ConstraintSet(
        constraints=(
            Constraint("a", "j1", 1, goals=(goal(0.10, 0.15, 0.20, 0.25),)),
            Constraint("hold", "j2", 2),
        )
    )
    after, _ = cmd.add_goal_edit(base, 1, goal(0.60, 0.65, 0.70, 0.75))
    hit = affected_frames(base, after, TIMES)
    assert hit[10:26].all() and hit[60:76].all()


def test_a_goal_change_affects_the_whole_run_of_active_frames_it_touches():
    # Goals of two constraints whose windows overlap make one run of active frames, 10..55: the
    # solver solves it as one unit (continuation), so a change of the first goal alone reaches
    # the frames only the second goal covers.
    windows = [(0.10, 0.15, 0.30, 0.35), (0.30, 0.35, 0.50, 0.55), (0.80, 0.82, 0.85, 0.90)]
    made = [Constraint(f"c{k}", f"j{k}", 1 + k, goals=(goal(*w),)) for k, w in enumerate(windows)]
    before = ConstraintSet(constraints=tuple(made))
    after = cmd.goal_field_edit(before, 0, 0, value=(1.0, 2.0, 3.0))
    hit = affected_frames(before, after, TIMES)
    assert hit[10:56].all()  # the whole run, constraint b's part included
    assert not hit[60:].any() and not hit[:9].any()  # the other run is untouched


def test_no_change_affects_nothing():
    s = two_constraints()
    assert not affected_frames(s, replace(s), TIMES).any()


@pytest.fixture
def doc(clip_path):
    d = Document()
    d.load(read_bvh(clip_path), arm_set(clip_path), clip_path=str(clip_path))
    return d


def test_load_marks_every_frame_pending_and_tells_subscribers(clip_path):
    d = Document()
    events = []
    d.subscribe(events.append)
    d.load(read_bvh(clip_path), arm_set(clip_path))
    assert events[:1] == ["clip"] and "paths" in events
    assert d.pending.all() and d.errors.shape == (d.n_frames, 2)
    np.testing.assert_array_equal(d.edited_channels, d.clip.channels)
    assert d.selection == Selection(-1, 0, -1)


def test_a_solution_for_an_older_revision_is_refused(doc):
    revision = doc.revision
    doc.pending[:] = False
    frames = np.array([3, 4])
    solved = doc.clip.channels[frames] + 1.0
    doc.replace_set(cmd.constraint_field_edit(doc.cset, 1, priority=3))
    assert doc.revision == revision + 1
    assert not doc.apply_solution(revision, frames, solved, np.ones((2, 2)))
    np.testing.assert_array_equal(doc.edited_channels, doc.clip.channels)
    assert doc.apply_solution(doc.revision, frames, solved, np.ones((2, 2)))
    np.testing.assert_array_equal(doc.edited_channels[frames], solved)
    assert not doc.pending[frames].any()


def test_a_set_that_does_not_fit_the_clip_changes_nothing(doc):
    before, revision, pending = doc.cset, doc.revision, doc.pending.copy()
    bad = cmd.constraint_field_edit(doc.cset, 0, effector="no_such_joint")
    with pytest.raises(ConstraintSetError):
        doc.replace_set(bad)
    assert doc.cset is before and doc.revision == revision
    np.testing.assert_array_equal(doc.pending, pending)


def test_errors_follow_their_constraint_by_name(doc):
    doc.errors[:, 0] = 1.0
    doc.errors[:, 1] = 2.0
    doc.replace_set(cmd.remove_constraint_edit(doc.cset, 0))
    assert doc.errors.shape[1] == 1 and (doc.errors[:, 0] == 2.0).all()


def test_selection_is_kept_valid_when_goals_and_constraints_go(doc):
    doc.select(joint=5, constraint=1, goal=0)
    assert doc.selection == Selection(5, 1, 0)
    doc.replace_set(cmd.remove_goal_edit(doc.cset, 1, 0))
    assert doc.selection == Selection(5, 1, -1)
    doc.replace_set(cmd.remove_constraint_edit(doc.cset, 1))
    assert doc.selection == Selection(5, -1, -1)
    doc.select(joint=10_000)
    assert doc.selection.joint == -1


def test_frame_is_clamped_and_only_real_moves_are_told(doc):
    events = []
    doc.subscribe(events.append)
    doc.set_frame(10_000)
    assert doc.frame == doc.n_frames - 1
    doc.set_frame(doc.n_frames + 5)
    assert events == ["frame"]


def test_the_model_side_of_the_editor_imports_without_qt():
    """document, commands, actions, scene and edit_slots are the Qt-free model (principle 7):
    they import with PySide6, pyqtgraph and OpenGL made unimportable."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in {'PySide6', 'pyqtgraph', 'OpenGL', 'shiboken6'}:\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import defmove_gui.document, defmove_gui.commands, defmove_gui.actions\n"
        "import defmove_gui.scene, defmove_gui.edit_slots\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
