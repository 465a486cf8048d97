"""GUI test setup: a Qt platform that works here, shared GL contexts, short clips, a window.

Under CI (`xvfb-run ... env QT_QPA_PLATFORM=xcb python -m pytest`) the xcb platform renders GL;
with no display at all the offscreen platform runs every non-GL test (Qt would otherwise abort
the whole process). pyqtgraph shares shader programs between GL views, so contexts must be
shared, which only counts before the QApplication exists (gui-testing.md).
"""

from __future__ import annotations

import gc
import os
import threading

if not os.environ.get("QT_QPA_PLATFORM"):
    os.environ["QT_QPA_PLATFORM"] = "xcb" if os.environ.get("DISPLAY") else "offscreen"

from pathlib import Path

import numpy as np
import pytest
from PySide6.QtCore import QCoreApplication, Qt
from PySide6.QtWidgets import QApplication

if QApplication.instance() is None:
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)

from solver.files.bvh import read_bvh, write_bvh
from solver.kinematics import forward_kinematics
from solver.sets.io import save_constraint_set
from solver.sets.model import Constraint, ConstraintSet, Goal
from tests.conftest import SHARED_BVH

# The CMU dance the bundled demo comes from (SOURCES.md), cut short to keep the tests fast.
DANCE = SHARED_BVH / "cmu_05_11_dance_pirouette.bvh"
FIRST, COUNT = 200, 48  # frames 200..247 of the dance: 0.4 s at 120 fps
SOLVE_TIMEOUT_MS = 30_000


def short_dance(path: Path, first: int = FIRST, count: int = COUNT) -> Path:
    """Write `count` frames of the dance from `first` to `path` (a real BVH file)."""
    clip = read_bvh(DANCE)
    write_bvh(clip.with_channels(clip.channels[first : first + count]), path)
    return path


def arm_set(clip_path: Path) -> ConstraintSet:
    """The demo's kind of edit on a short clip: a right-elbow goal at P1, a wrist goal at P2,
    both fully on in the middle of the clip and moved from the original pose."""
    clip = read_bvh(clip_path)
    names = clip.skeleton.names
    p = forward_kinematics(clip.skeleton, clip.channels).p_world
    mid = clip.n_frames // 2
    T = clip.duration
    timing = (0.15 * T, 0.35 * T, 0.65 * T, 0.85 * T)
    elbow = p[mid, names.index("rForeArm")] + np.array([0.0, 8.0, 4.0])
    wrist = p[mid, names.index("rHand")] + np.array([0.0, 20.0, 6.0])
    return ConstraintSet(
        constraints=(
            Constraint(
                "right elbow",
                "rForeArm",
                1,
                goals=(Goal("position", tuple(map(float, elbow)), timing),),
            ),
            Constraint(
                "right wrist",
                "rHand",
                2,
                goals=(Goal("position", tuple(map(float, wrist)), timing),),
            ),
        )
    )


@pytest.fixture(autouse=True)
def _collect_qt_garbage_in_the_main_thread():
    """After each editor test (its windows closed by then: this fixture is set up first, torn
    down last), the cycles it left are collected here in the main thread, and automatic
    collection is back on for the tests that follow (a MainWindow turns it off:
    defmove_gui.ui_gc)."""
    yield
    gc.collect()
    gc.enable()


@pytest.fixture
def clip_path(tmp_path: Path) -> Path:
    return short_dance(tmp_path / "short_dance.bvh")


@pytest.fixture
def set_path(tmp_path: Path, clip_path: Path) -> Path:
    path = tmp_path / "arm_edit.json"
    save_constraint_set(arm_set(clip_path), path)
    return path


@pytest.fixture
def settings(tmp_path: Path):
    from defmove_gui.settings import Settings

    return Settings(str(tmp_path / "settings.ini"))


def _quiet_close(w) -> None:
    """Before pytest-qt closes a window: nothing unsaved and no export waiting (no prompt), no
    worker left. A value typed into a field is committed first: closing commits it, which would
    make the set unsaved again and ask (a modal question that hangs the test)."""
    from defmove_gui.field_keys import commit_typed_field

    commit_typed_field()
    w.mark_saved()
    w.files.cancel_exports()
    w.solver.shutdown()


@pytest.fixture
def make_window(qtbot, settings):
    """Build real MainWindows (shown), closed at the end of the test without any prompt."""
    from defmove_gui.main_window import MainWindow

    def make():
        w = MainWindow(settings)
        qtbot.addWidget(w, before_close_func=_quiet_close)
        w.resize(1280, 800)
        w.show()
        qtbot.waitExposed(w)
        return w

    return make


@pytest.fixture
def window(make_window, clip_path, set_path, qtbot):
    """A window editing the short dance with the two-level arm set, fully solved."""
    w = make_window()
    assert w.files.load(clip_path, set_path), w.errors_shown
    wait_solved(qtbot, w)
    return w


def wait_solved(qtbot, w) -> None:
    """Wait (event loop running) until no frame is pending and no job runs."""
    qtbot.waitUntil(lambda: not w.solver.busy and not w.doc.pending.any(), timeout=SOLVE_TIMEOUT_MS)


def undo_all(qtbot, w, steps: int, start: ConstraintSet) -> None:
    """Check the undo stack holds exactly `steps` edits, undo them all from the Edit menu, check
    the set is `start` again and wait for the re-solve."""
    assert w.undo_stack.count() == steps
    for _ in range(steps):
        w.menus.undo_action.trigger()
    assert w.doc.cset == start
    wait_solved(qtbot, w)


def show_view(qtbot, width: int, height: int):
    """A SkeletonView alone in its widget, `width` x `height`, shown and its GL window exposed
    (a native child window: it is mapped after the widget), closed at the end of the test."""
    from defmove_gui.viewport.skeleton_view import SkeletonView

    v = SkeletonView()
    qtbot.addWidget(v.widget)
    v.widget.resize(width, height)
    v.widget.show()
    qtbot.waitExposed(v.widget)
    qtbot.waitUntil(lambda: v.isExposed() and (v.width(), v.height()) == (width, height))
    return v


def mouse(widget, kind: str, xy, button=None, buttons=None, mods=None) -> None:
    """Send one real mouse event at widget pixel `xy` ("press", "move", "release", "double");
    QTest's mouseMove does not carry held buttons, so drags are built from these."""
    from PySide6.QtCore import QEvent, QPointF
    from PySide6.QtGui import QMouseEvent

    types = {
        "press": QEvent.Type.MouseButtonPress,
        "move": QEvent.Type.MouseMove,
        "release": QEvent.Type.MouseButtonRelease,
        "double": QEvent.Type.MouseButtonDblClick,
    }
    button = Qt.MouseButton.LeftButton if button is None else button
    if buttons is None:
        buttons = Qt.MouseButton.NoButton if kind == "release" else button
    pos = QPointF(float(xy[0]), float(xy[1]))
    ev = QMouseEvent(
        types[kind],
        pos,
        widget.mapToGlobal(pos),
        Qt.MouseButton.NoButton if kind == "move" else button,
        buttons,
        mods or Qt.KeyboardModifier.NoModifier,
    )
    QApplication.sendEvent(widget, ev)


def _paced_moves():
    """Call after each move of a drag: runs the event loop and keeps the moves at most
    pyqtgraph's `mouseRateLimit` a second (100), as a hand makes them. pyqtgraph's plots drop
    moves that come sooner than that after the last one, so a drag sent faster (an event loop
    with little to draw) would never start on the timeline."""
    import time

    import pyqtgraph as pg

    gap = 1.0 / max(float(pg.getConfigOption("mouseRateLimit")), 1.0) + 0.001
    last = time.perf_counter()
    while True:
        QApplication.processEvents()
        while time.perf_counter() - last < gap:
            QApplication.processEvents()
            time.sleep(0.001)
        last = time.perf_counter()
        yield


def drag(widget, start, end, steps: int = 6) -> None:
    """Press at `start`, move in `steps` to `end` with the left button held, release."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    mouse(widget, "press", start)
    pace = _paced_moves()
    for s in range(1, steps + 1):
        mouse(widget, "move", start + (end - start) * s / steps)
        next(pace)
    mouse(widget, "release", end)
    QApplication.processEvents()


def start_drag(widget, start, step, steps: int = 4) -> None:
    """Press at `start` and move `steps` times by `step` pixels, the left button held (a drag
    left in progress, to be finished or cancelled by the test)."""
    start = np.asarray(start, float)
    mouse(widget, "press", start)
    pace = _paced_moves()
    for s in range(1, steps + 1):
        mouse(widget, "move", start + np.asarray(step, float) * s)
        next(pace)


def press_escape(qtbot, window, widget) -> None:
    """Esc as the animator presses it: to `widget` in the active window (shortcuts need it)."""
    from PySide6.QtTest import QTest

    window.activateWindow()
    qtbot.waitUntil(window.isActiveWindow, timeout=3000)
    QTest.keyClick(widget, Qt.Key.Key_Escape)
    QApplication.processEvents()


def farthest_from(points: np.ndarray, others: np.ndarray) -> int:
    """Index of the point of `points` (N, 2) farthest from every point of `others` (M, 2):
    where a press on a drawn curve cannot land on a neighbouring one."""
    return int(np.argmax([np.min(np.linalg.norm(others - p, axis=1)) for p in points]))


def drop_files(window, paths) -> bool:
    """Drag `paths` onto the window and drop them; True when the drop was accepted."""
    from PySide6.QtCore import QMimeData, QPointF, QUrl
    from PySide6.QtGui import QDragEnterEvent, QDropEvent

    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(p)) for p in paths])
    pos = QPointF(window.width() / 2, window.height() / 2)
    enter = QDragEnterEvent(
        pos,
        Qt.DropAction.CopyAction,
        mime,
        Qt.MouseButton.LeftButton,
        Qt.KeyboardModifier.NoModifier,
    )
    QApplication.sendEvent(window, enter)
    if not enter.isAccepted():
        return False
    ev = QDropEvent(
        pos,
        Qt.DropAction.CopyAction,
        mime,
        Qt.MouseButton.LeftButton,
        Qt.KeyboardModifier.NoModifier,
    )
    QApplication.sendEvent(window, ev)
    return ev.isAccepted()


class ViewSpy:
    """Records what the window hands to its SkeletonView through the view's public API."""

    def __init__(self, view):
        self.pose = None
        self.markers = None
        real_pose, real_markers = view.set_pose, view.set_goal_markers

        def set_pose(p_world, end_sites=None):
            self.pose = np.array(p_world)
            real_pose(p_world, end_sites)

        def set_goal_markers(markers):
            self.markers = list(markers)
            real_markers(markers)

        view.set_pose = set_pose
        view.set_goal_markers = set_goal_markers


@pytest.fixture
def view_spy(window):
    spy = ViewSpy(window.view)
    window.view_link.refresh_view()
    return spy


class SpiedPrep:
    """A real PreparedEdit whose `solve` / `solve_frame` calls are recorded by its `SolverSpy`
    (and may be held or made to fail by the spy's hooks, on the solving thread)."""

    def __init__(self, spy: SolverSpy, prep, bound):
        self.spy, self.prep, self.bound = spy, prep, bound

    def solve(self, frames=None, **kw):
        n = self.spy.before("solve", np.array(frames), self.bound)
        result = self.prep.solve(frames, **kw)
        self.spy.after("solve", n)
        return result

    def solve_frame(self, frame, start=None):
        n = self.spy.before("frame", int(frame), self.bound)
        result = self.prep.solve_frame(frame, start)
        self.spy.after("frame", n)
        return result


class SolverSpy:
    """Stands in for `defmove_gui.workers.prepare_edit`: real preparations, every solve call
    recorded in `calls` as (kind, frames, bound) with kind "solve" (frames: array) or "frame"
    (a preview: one frame index). When set, `hooks[kind](n)` runs before the n-th call of a
    kind (from 1) and `hooks[kind + " done"](n)` after it returned."""

    def __init__(self, real):
        self.real = real
        self.calls: list[tuple] = []
        self.hooks: dict = {}
        self._lock = threading.Lock()

    def __call__(self, clip, bound, settings=None, reuse=None):
        # The cache hands back the spied preparation it holds: retarget the real one inside.
        real_reuse = reuse.prep if isinstance(reuse, SpiedPrep) else reuse
        return SpiedPrep(self, self.real(clip, bound, settings, reuse=real_reuse), bound)

    def before(self, kind: str, frames, bound) -> int:
        with self._lock:
            self.calls.append((kind, frames, bound))
            n = sum(1 for c in self.calls if c[0] == kind)
        self._run_hook(kind, n)
        return n

    def after(self, kind: str, n: int) -> None:
        self._run_hook(kind + " done", n)

    def _run_hook(self, name: str, n: int) -> None:
        hook = self.hooks.get(name)
        if hook is not None:
            hook(n)

    def of(self, kind: str) -> list[tuple]:
        with self._lock:
            return [c for c in self.calls if c[0] == kind]


@pytest.fixture
def solver_spy(monkeypatch):
    """Every preparation the window's solver makes from now on is a `SolverSpy`'s."""
    from defmove_gui import workers

    spy = SolverSpy(workers.prepare_edit)
    monkeypatch.setattr(workers, "prepare_edit", spy)
    return spy
