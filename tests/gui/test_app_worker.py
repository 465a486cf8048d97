"""The background re-solve: current frame first, cancel and restart, never a stale result."""

from __future__ import annotations

import threading

import numpy as np

from defmove_gui import workers
from solver.ik.edit import edit_clip
from tests.gui.conftest import wait_solved


def fresh_solution(doc) -> np.ndarray:
    """What `defmove apply` computes for the document's set now: every frame, from scratch."""
    return edit_clip(doc.clip, doc.bound).clip.channels


def test_the_current_frame_is_solved_first(window, qtbot, monkeypatch):
    w = window
    calls = []
    real = workers.edit_clip

    def spy(clip, bound, *, frames=None, **kw):
        calls.append(np.array(frames))
        return real(clip, bound, frames=frames, **kw)

    monkeypatch.setattr(workers, "edit_clip", spy)
    w.doc.set_frame(w.doc.n_frames // 2)
    w.actions.set_priority(1, 1)
    wait_solved(qtbot, w)
    assert calls[0].tolist() == [w.doc.frame]
    solved = np.concatenate(calls)
    assert sorted(solved.tolist()) == sorted(set(solved.tolist()))  # no frame twice
    np.testing.assert_allclose(w.doc.edited_channels, fresh_solution(w.doc), atol=1e-9)


def test_rapid_edits_cancel_and_restart_and_the_last_edit_wins(window, qtbot):
    w = window
    w.solver.chunk_frames = 4  # many small chunks, so edits land while a job runs
    started, cancelled = w.solver.jobs_started, w.solver.jobs_cancelled
    base = np.array(w.doc.cset.constraints[1].goals[0].value)
    for i in range(12):
        w.actions.set_goal_value(1, 0, base + np.array([0.0, 1.5 * i, 0.0]))
        qtbot.wait(3)
    wait_solved(qtbot, w)
    assert w.solver.jobs_started - started >= 2
    assert w.solver.jobs_cancelled - cancelled >= 1
    assert w.undo_stack.count() == 1  # twelve value edits in a row: one undo step
    np.testing.assert_allclose(w.doc.edited_channels, fresh_solution(w.doc), atol=1e-9)


def test_a_result_that_finishes_after_the_next_edit_never_reaches_the_view(
    window, view_spy, qtbot, monkeypatch
):
    w = window
    release = threading.Event()
    first_call = threading.Event()
    real = workers.edit_clip

    def late(clip, bound, **kw):
        result = real(clip, bound, **kw)
        if not first_call.is_set():
            first_call.set()
            release.wait(10)  # finish only after the next edit has been made
        return result

    monkeypatch.setattr(workers, "edit_clip", late)
    solutions = []
    w.doc.subscribe(lambda e: e == "solution" and solutions.append(w.doc.revision))
    w.doc.set_frame(w.doc.n_frames // 2)
    w.actions.set_priority(0, 4)  # edit A: its job blocks inside the solver
    qtbot.waitUntil(first_call.is_set, timeout=10_000)
    stale_revision = w.doc.revision
    w.actions.set_priority(0, 5)  # edit B while A's result is still on its way
    refused = w.solver.chunks_refused
    release.set()
    wait_solved(qtbot, w)
    assert w.solver.chunks_refused > refused  # A's late chunk was refused
    assert stale_revision not in solutions  # and never announced to the views
    np.testing.assert_allclose(w.doc.edited_channels, fresh_solution(w.doc), atol=1e-9)
    qtbot.wait(20)  # the queued view refresh
    np.testing.assert_allclose(view_spy.pose, w.doc.edited_pose_at(w.doc.frame).p_world[0])


def test_progress_shows_in_the_status_bar(window, qtbot):
    w = window
    w.solver.chunk_frames = 2
    seen = []
    w.solver.progress.connect(lambda done, total, a, b: seen.append((done, total)))
    w.actions.set_priority(1, 1)
    wait_solved(qtbot, w)
    assert seen and seen[-1][0] == seen[-1][1] and seen[-1][1] > 1
    assert w.status.solve_label.text() == "solved" and not w.status.solve_bar.isVisible()


def test_a_solver_failure_is_told_not_swallowed(window, qtbot, monkeypatch):
    def broken(*args, **kwargs):
        raise FloatingPointError("singular matrix in level 2")

    monkeypatch.setattr(workers, "edit_clip", broken)
    window.actions.set_priority(1, 1)
    qtbot.waitUntil(lambda: bool(window.errors_shown), timeout=5000)
    title, message = window.errors_shown[0]
    assert title == "The solver failed" and "singular matrix in level 2" in message
    assert not window.solver.busy
