"""A goal drag in the real window: the current frame's pose follows every move (a preview solved
off the UI thread for the newest target only), the real re-solve after the release gives what
`defmove apply` gives, the drag is one undo step, and nothing solves before the solver is ready.
"""

from __future__ import annotations

import threading

import numpy as np
from PySide6.QtWidgets import QApplication

from defmove_gui import scene, workers
from defmove_gui.status import PREPARING
from solver.ik.edit import edit_clip
from tests.gui.conftest import mouse, wait_solved

WRIST = 1  # the arm set's constraints: 0 the right elbow (P1), 1 the right wrist (P2)
STEP = np.array([9.0, -6.0])  # pixels per move: past the drag threshold from the first one


def settle(qtbot) -> None:
    """Let queued signals and view refreshes run."""
    QApplication.processEvents()
    qtbot.wait(5)


def grab_wrist_goal(w, qtbot) -> np.ndarray:
    """Go to the middle frame (both goals fully on); the wrist goal's marker in widget pixels."""
    w.doc.set_frame(w.doc.n_frames // 2)
    settle(qtbot)
    return w.view.project_clip_points(scene.goal_world(w.doc, WRIST, 0)[None])[0]


def wait_preview_of_newest_target(w, qtbot) -> None:
    """Until the preview solved for the document's current set is shown and drawn."""
    solver, doc = w.solver, w.doc
    settle(qtbot)  # the move reaches the set first
    qtbot.waitUntil(
        lambda: (
            solver.last_preview is not None and solver.last_preview.request.revision == doc.revision
        ),
        timeout=10_000,
    )
    settle(qtbot)


def hand(w, pose: np.ndarray) -> np.ndarray:
    return pose[w.doc.clip.skeleton.names.index("rHand")]


def test_the_current_frame_follows_every_move_then_the_release_solves_for_real(
    window, view_spy, qtbot
):
    w, doc = window, window.doc
    start = grab_wrist_goal(w, qtbot)
    set_before, channels_before = doc.cset, np.array(doc.edited_channels)
    mouse(w.view, "press", start)
    shown = [view_spy.pose.copy()]
    goals = [scene.goal_world(doc, WRIST, 0)]
    for s in range(1, 7):
        mouse(w.view, "move", start + STEP * s)
        wait_preview_of_newest_target(w, qtbot)
        shown.append(view_spy.pose.copy())
        goals.append(scene.goal_world(doc, WRIST, 0))
        # drawn during the drag, as a preview: the frame still waits for its real solution
        assert w.actions.live_active and w.undo_stack.count() == 0
        assert doc.pending[doc.frame]
        np.testing.assert_allclose(shown[-1], doc.edited_pose_at(doc.frame).p_world[0])
        # the hand moved on this move, the way the goal moved
        moved, pulled = hand(w, shown[-1]) - hand(w, shown[-2]), goals[-1] - goals[-2]
        assert np.dot(moved, pulled) > 0.1 * np.dot(pulled, pulled), f"move {s}"
    assert not w.solver.busy  # the rest of the range waits for the release
    assert w.status.solve_label.text().startswith(f"frame {doc.frame} follows the drag")

    mouse(w.view, "release", start + STEP * 6)
    wait_solved(qtbot, w)
    assert w.undo_stack.count() == 1 and w.undo_stack.text(0) == "Move goal 1 of right wrist"
    expected = edit_clip(doc.clip, doc.bound).clip.channels
    np.testing.assert_allclose(doc.edited_channels, expected, atol=1e-9)
    settle(qtbot)
    np.testing.assert_allclose(view_spy.pose, doc.edited_pose_at(doc.frame).p_world[0])

    w.menus.undo_action.trigger()
    assert doc.cset == set_before
    wait_solved(qtbot, w)
    np.testing.assert_allclose(doc.edited_channels, channels_before, atol=1e-9)


def test_moves_faster_than_the_solver_are_coalesced_and_the_last_target_is_drawn(
    window, view_spy, qtbot, solver_spy
):
    w, doc = window, window.doc
    start = grab_wrist_goal(w, qtbot)
    held, release = threading.Event(), threading.Event()

    def hold_first(n):
        if n == 1:  # the first preview takes as long as the next fifteen moves
            held.set()
            release.wait(10)

    solver_spy.hooks["frame"] = hold_first
    replaced = w.solver.previews.replaced
    mouse(w.view, "press", start)
    mouse(w.view, "move", start + STEP)
    settle(qtbot)
    qtbot.waitUntil(held.is_set, timeout=5000)
    for s in range(2, 17):
        mouse(w.view, "move", start + STEP * s)
        settle(qtbot)  # each move reaches the set (and asks for a preview)
    release.set()
    wait_preview_of_newest_target(w, qtbot)
    previews = solver_spy.of("frame")
    assert len(previews) == 2  # the held one, then the newest only: never a queue
    assert previews[-1][2] is doc.bound  # solved for the last target
    assert w.solver.previews.replaced - replaced == 14  # the 15 later moves: one waited
    np.testing.assert_allclose(doc.edited_channels[doc.frame], w.solver.last_preview.channels)
    np.testing.assert_allclose(view_spy.pose, doc.edited_pose_at(doc.frame).p_world[0])
    mouse(w.view, "release", start + STEP * 16)
    wait_solved(qtbot, w)
    assert w.undo_stack.count() == 1
    np.testing.assert_allclose(
        doc.edited_channels, edit_clip(doc.clip, doc.bound).clip.channels, atol=1e-9
    )


def test_a_preview_that_lands_after_the_real_solution_is_refused(window, qtbot, solver_spy):
    w, doc = window, window.doc
    doc.set_frame(doc.n_frames // 2)
    held, release = threading.Event(), threading.Event()

    def hold_first(n):
        if n == 1:
            held.set()
            release.wait(10)

    solver_spy.hooks["frame done"] = hold_first
    w.actions.set_priority(WRIST, 1)  # previews the current frame, then the real solve
    qtbot.waitUntil(held.is_set, timeout=5000)
    wait_solved(qtbot, w)  # the real solution is in while the preview is held
    refused = w.solver.previews_refused
    release.set()
    qtbot.waitUntil(lambda: w.solver.previews_refused > refused, timeout=5000)
    np.testing.assert_allclose(
        doc.edited_channels, edit_clip(doc.clip, doc.bound).clip.channels, atol=1e-9
    )


def test_a_preview_solved_for_an_older_edit_is_never_shown(window, qtbot, solver_spy):
    w, doc = window, window.doc
    doc.set_frame(doc.n_frames // 2)
    preview_held, previews_go, jobs_go = threading.Event(), threading.Event(), threading.Event()

    def hold_first_preview(n):
        if n == 1:
            preview_held.set()
            previews_go.wait(10)

    solver_spy.hooks["frame done"] = hold_first_preview
    solver_spy.hooks["solve"] = lambda n: jobs_go.wait(10)  # no real solution meanwhile
    seen = w.solver.previews_shown + w.solver.previews_refused
    refused = w.solver.previews_refused
    w.actions.set_priority(WRIST, 1)  # edit A: its preview is held once solved
    qtbot.waitUntil(preview_held.is_set, timeout=5000)
    w.actions.set_priority(WRIST, 3)  # edit B
    previews_go.set()
    qtbot.waitUntil(
        lambda: w.solver.previews_shown + w.solver.previews_refused == seen + 2, timeout=5000
    )
    assert w.solver.previews_refused == refused + 1  # A's, solved for a set no longer there
    assert w.solver.last_preview.request.revision == doc.revision  # B's is shown
    jobs_go.set()
    wait_solved(qtbot, w)
    np.testing.assert_allclose(
        doc.edited_channels, edit_clip(doc.clip, doc.bound).clip.channels, atol=1e-9
    )


def test_the_status_says_preparing_while_the_kernels_warm_up_and_edits_wait_for_them(
    make_window, clip_path, set_path, qtbot, monkeypatch
):
    release = threading.Event()
    warmed_on = []

    def slow_warm_up():
        warmed_on.append(threading.current_thread())
        release.wait(30)

    monkeypatch.setattr(workers, "warm_up_kernels", slow_warm_up)
    w = make_window()
    assert w.files.load(clip_path, set_path), w.errors_shown
    doc = w.doc
    original = np.array(doc.edited_channels)
    doc.set_frame(doc.n_frames // 2)
    w.actions.set_priority(WRIST, 1)  # an edit made while the kernels compile
    qtbot.wait(200)  # the event loop runs meanwhile: the UI does not wait for the warm-up
    assert warmed_on and warmed_on[0] is not threading.main_thread()
    assert w.status.solve_label.text() == PREPARING
    assert not w.solver.is_ready and w.solver.jobs_started == 0
    assert doc.pending.all() and np.array_equal(doc.edited_channels, original)  # not solved
    release.set()
    wait_solved(qtbot, w)
    assert w.solver.is_ready and w.status.solve_label.text() == "solved"
    np.testing.assert_allclose(
        doc.edited_channels, edit_clip(doc.clip, doc.bound).clip.channels, atol=1e-9
    )
