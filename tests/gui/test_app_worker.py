"""The background re-solve: current frame first, cancel and restart, never a stale result."""

from __future__ import annotations

import os
import sys
import threading

import numpy as np
import pytest

from defmove_gui import workers
from solver.ik.edit import edit_clip
from tests.gui.conftest import wait_solved


def fresh_solution(doc) -> np.ndarray:
    """What `defmove apply` computes for the document's set now: every frame, from scratch."""
    return edit_clip(doc.clip, doc.bound).clip.channels


def test_solve_calls_are_runs_of_pending_frames_the_one_at_the_cursor_first():
    pending = np.array([3, 4, 5, 9, 10, 20, 21, 22, 23])
    calls = workers.solve_calls(pending, current=10)
    assert [c.tolist() for c in calls] == [[9, 10], [20, 21, 22, 23], [3, 4, 5]]
    after_all = workers.solve_calls(pending, current=30)  # past the last run: from the start
    assert [c.tolist() for c in after_all] == [[3, 4, 5], [9, 10], [20, 21, 22, 23]]
    capped = workers.solve_calls(pending, current=21, most=3)
    assert [c.tolist() for c in capped] == [[20, 21, 22], [23], [3, 4, 5], [9, 10]]
    assert workers.solve_calls(np.zeros(0, dtype=np.int64), 0) == []


def test_the_current_frame_is_previewed_and_its_run_solved_first(window, qtbot, solver_spy):
    w = window
    built = w.solver.cache.built
    w.doc.set_frame(w.doc.n_frames // 2)
    w.actions.set_priority(1, 1)
    wait_solved(qtbot, w)
    previews, solves = solver_spy.of("frame"), solver_spy.of("solve")
    assert [c[1] for c in previews] == [w.doc.frame]
    assert w.doc.frame in solves[0][1]
    solved = np.concatenate([c[1] for c in solves])
    assert sorted(solved.tolist()) == sorted(set(solved.tolist()))  # no frame twice
    assert len(solves) == 1  # one run of pending frames: one call
    assert w.solver.cache.built == built + 1  # the preview and the job shared one preparation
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
    window, view_spy, qtbot, solver_spy
):
    w = window
    release = threading.Event()
    first_call = threading.Event()

    def late(n):
        if n == 1:  # the first real solve is handed over only after the next edit
            first_call.set()
            release.wait(10)

    solver_spy.hooks["solve done"] = late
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


def test_a_solver_failure_is_told_not_swallowed(window, qtbot, solver_spy):
    def broken(n):
        raise FloatingPointError("singular matrix in level 2")

    solver_spy.hooks["solve"] = solver_spy.hooks["frame"] = broken
    window.actions.set_priority(1, 1)
    qtbot.waitUntil(lambda: bool(window.errors_shown), timeout=5000)
    title, message = window.errors_shown[0]
    assert title == "The solver failed" and "singular matrix in level 2" in message
    assert not window.solver.busy


def _nice_of_this_thread() -> int:
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_lowering_a_threads_priority_leaves_the_caller_and_other_threads_alone():
    seen = {}

    def worker():
        seen["before"] = _nice_of_this_thread()
        seen["lowered"] = workers.lower_this_threads_priority(5)
        seen["after"] = _nice_of_this_thread()
        child = threading.Thread(target=lambda: seen.setdefault("child", _nice_of_this_thread()))
        child.start()
        child.join()

    main = _nice_of_this_thread()
    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen["lowered"]
    assert seen["after"] == min(19, seen["before"] + 5)
    assert seen["child"] == seen["after"]  # the solver's pool threads inherit it
    assert _nice_of_this_thread() == main


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="per-thread nice is Linux's")
def test_the_background_solve_runs_below_the_ui_and_the_preview_does_not(window, qtbot, solver_spy):
    """The UI thread and the drag preview keep their priority; the whole-range re-solve (and
    the threads it starts) runs `BACKGROUND_NICE` lower, so it never takes the cores the
    window draws with."""
    w = window
    nice = {}
    solver_spy.hooks["solve"] = lambda n: nice.setdefault("solve", _nice_of_this_thread())
    solver_spy.hooks["frame"] = lambda n: nice.setdefault("frame", _nice_of_this_thread())
    ui = _nice_of_this_thread()
    w.doc.set_frame(w.doc.n_frames // 2)
    w.actions.set_priority(1, 1)
    wait_solved(qtbot, w)
    assert nice["frame"] == ui
    assert nice["solve"] == min(19, ui + workers.BACKGROUND_NICE)
    assert _nice_of_this_thread() == ui
