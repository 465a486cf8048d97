"""The 3D view as a native GL window in the editor (issue 7): a `QOpenGLWindow` held by a
window container, not a widget. What that could break, driven on the real window under Xvfb:
the window's shortcuts with the view focused, a click giving it the focus, a file dropped on
the view, a framebuffer grab that shows the view as it is now, the window's picture with the
view in it, the context menu where the click was, the notice bar beside (not under) the view,
the view going away with its window, and its frames multisampled when still but not while a
drag is live."""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QCoreApplication, QEvent, QMimeData, QPoint, QPointF, Qt, QUrl
from PySide6.QtGui import QDragEnterEvent, QDropEvent, QGuiApplication, QImage
from PySide6.QtOpenGL import QOpenGLWindow
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication
from shiboken6 import Shiboken

from defmove_gui import scene
from defmove_gui.viewport.skeleton_view import SAMPLES, STILL_MS, SkeletonView, grab_window
from tests.gui.conftest import mouse, short_dance, wait_solved

Mod = Qt.KeyboardModifier


def active(qtbot, w) -> None:
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=3000)  # shortcuts need the active window
    QApplication.processEvents()


def focus_view(qtbot, w) -> None:
    """A click on empty space in the view, as the animator gives it the keyboard."""
    active(qtbot, w)
    w.tree.tree.setFocus()  # the focus elsewhere first
    qtbot.waitUntil(lambda: not w.view.hasFocus(), timeout=2000)
    QTest.mouseClick(w.view, Qt.MouseButton.LeftButton, Mod.NoModifier, QPoint(8, 8))
    qtbot.waitUntil(w.view.hasFocus, timeout=2000)


def rgb(img: QImage) -> np.ndarray:
    img = img.convertToFormat(QImage.Format.Format_RGB888)
    h, w = img.height(), img.width()
    a = np.frombuffer(img.constBits(), np.uint8).reshape(h, img.bytesPerLine())
    return a[:, : 3 * w].reshape(h, w, 3).astype(int)


def test_the_view_is_a_gl_window_in_a_container(window):
    w = window
    assert isinstance(w.view, SkeletonView)
    assert w.centralWidget().isAncestorOf(w.view.widget)
    assert w.view.isExposed()
    assert (w.view.width(), w.view.height()) == (w.view.widget.width(), w.view.widget.height())


def test_a_click_focuses_the_view_and_the_window_shortcuts_still_work(window, qtbot):
    w = window
    focus_view(qtbot, w)
    assert QGuiApplication.focusWindow() is w.view
    assert QApplication.focusWidget() is w.view.widget
    frame = w.doc.frame
    QTest.keyClick(w.view, Qt.Key.Key_Right)  # the transport's step forward
    assert w.doc.frame == frame + 1
    QTest.keyClick(w.view, Qt.Key.Key_Space)  # play ...
    assert w.timeline.transport.playing
    QTest.keyClick(w.view, Qt.Key.Key_Space)  # ... and pause
    assert not w.timeline.transport.playing
    start = w.doc.cset
    w.doc.select(joint=w.doc.clip.skeleton.names.index("lHand"))
    QTest.keyClick(w.view, Qt.Key.Key_K, Mod.ControlModifier)  # add a constraint
    assert len(w.doc.cset.constraints) == len(start.constraints) + 1
    assert w.view.hasFocus()  # the shortcut did not take the focus away
    QTest.keyClick(w.view, Qt.Key.Key_Z, Mod.ControlModifier)  # undo
    assert w.doc.cset == start
    wait_solved(qtbot, w)


def test_view_keys_reach_the_view_window(window, qtbot):
    w = window
    focus_view(qtbot, w)
    w.doc.set_frame(w.doc.n_frames // 2)
    w.view_link.refresh_view()
    w.view.opts["distance"] *= 3.0
    QTest.keyClick(w.view, Qt.Key.Key_F)  # the view's own key: frame the character
    assert 0.7 <= w.view.character_screen_extent()[1] <= 0.9
    QTest.keyPress(w.view, Qt.Key.Key_X)  # held: the drag keeps to the X axis
    assert w.view._axis_keys.axis(Mod.NoModifier) == 0
    QTest.keyRelease(w.view, Qt.Key.Key_X)
    assert w.view._axis_keys.axis(Mod.NoModifier) is None


def drop_on_view(view: SkeletonView, paths, xy=(50.0, 40.0)) -> tuple[bool, bool]:
    """A drag entering the view's window and a drop there, as the window system delivers them
    to a native window; (enter accepted, drop accepted)."""
    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(str(p)) for p in paths])
    pos = QPointF(*xy)
    args = (pos, Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton, Mod.NoModifier)
    enter = QDragEnterEvent(*args)
    QApplication.sendEvent(view, enter)
    if not enter.isAccepted():
        return False, False
    drop = QDropEvent(*args)
    QApplication.sendEvent(view, drop)
    return True, drop.isAccepted()


def test_a_clip_dropped_on_the_view_opens(window, qtbot, tmp_path):
    w = window
    w.undo_stack.setClean()  # nothing unsaved: no question first
    other = short_dance(tmp_path / "dropped dance.bvh", first=300, count=30)
    assert drop_on_view(w.view, [other]) == (True, True)
    qtbot.waitUntil(lambda: w.doc.clip_path is not None and "dropped dance" in w.doc.clip_path)
    assert w.doc.n_frames == 30
    # something that is not a clip or a set is refused at the door
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    assert drop_on_view(w.view, [text]) == (False, False)
    wait_solved(qtbot, w)


def test_grab_framebuffer_shows_the_view_as_it_is_now(window, qtbot):
    w = window
    qtbot.wait(100)  # drawn and swapped: a QOpenGLWindow's back buffer is stale after a swap
    before = rgb(w.view.grabFramebuffer())
    dpr = w.view.devicePixelRatioF()
    assert before.shape[:2] == (round(w.view.height() * dpr), round(w.view.width() * dpr))
    w.view.setBackgroundColor((200, 30, 30))  # no event loop turn: nothing swapped since
    after = rgb(w.view.grabFramebuffer())
    corner = after[5, 5]
    assert np.abs(corner - (200, 30, 30)).max() <= 2, corner
    assert np.abs(before[5, 5] - corner).max() > 50


def test_the_window_picture_has_the_view_in_it(window, qtbot):
    w = window
    qtbot.wait(100)
    view = rgb(w.view.grabFramebuffer())
    whole = rgb(grab_window(w, w.view).toImage())
    at = w.view.widget.mapTo(w, QPoint(0, 0))
    dpr = w.view.devicePixelRatioF()
    x0, y0 = round(at.x() * dpr), round(at.y() * dpr)
    h, wd = view.shape[:2]
    inside = whole[y0 : y0 + h, x0 : x0 + wd]
    assert inside.shape == view.shape
    assert np.abs(inside - view).max() <= 2
    assert len(np.unique(inside.reshape(-1, 3), axis=0)) > 20  # the figure, not a flat colour


def test_the_context_menu_opens_where_the_right_click_was(window, qtbot):
    w = window
    qtbot.waitUntil(lambda: len(w.view._pose) > 0, timeout=5000)
    xy = (40.0, 30.0)  # empty space: the menu for no joint (centre of mass only)
    mouse(w.view, "press", xy, button=Qt.MouseButton.RightButton)
    mouse(w.view, "release", xy, button=Qt.MouseButton.RightButton)
    menu = w.view_link.context_menu
    qtbot.waitUntil(menu.isVisible, timeout=2000)
    assert menu.parentWidget() is w.view.widget
    where = w.view.mapToGlobal(QPoint(40, 30))
    assert (menu.pos() - where).manhattanLength() <= 2
    menu.close()


def test_the_notice_bar_sits_above_the_view_not_over_it(make_window, qtbot, tmp_path):
    w = make_window()
    w.files.load(short_dance(tmp_path / "no set.bvh"))  # no set: the "hold both feet" offer
    bar = w.notices.bar
    qtbot.waitUntil(bar.isVisible, timeout=2000)
    qtbot.waitUntil(lambda: bar.geometry().bottom() < w.view.widget.geometry().top())
    assert bar.width() == w.view.width()
    bar.remove_prefix("")  # every notice dismissed: the view takes the room back
    qtbot.waitUntil(lambda: w.view.widget.geometry().top() == 0)
    wait_solved(qtbot, w)


def test_the_view_goes_away_with_its_window(qtbot, settings):
    from defmove_gui.main_window import MainWindow

    w = MainWindow(settings)  # not handed to qtbot: deleted here
    w.show()
    qtbot.waitExposed(w)
    view = w.view
    qtbot.waitUntil(view.isExposed)
    assert Shiboken.isValid(view)
    w.undo_stack.setClean()
    w.solver.shutdown()
    w.close()
    w.deleteLater()
    QCoreApplication.sendPostedEvents(None, QEvent.Type.DeferredDelete)
    assert not Shiboken.isValid(view)  # the container deleted the GL window with itself


def drawn(qtbot, view: SkeletonView, samples: int) -> None:
    """Until the view has drawn a frame with `samples` samples per pixel."""
    view.update()
    qtbot.waitUntil(lambda: view.last_frame_samples == samples, timeout=3000)


def test_frames_are_multisampled_when_still_and_not_while_a_drag_is_live(window, qtbot):
    w, view = window, window.view
    w.doc.set_frame(w.doc.n_frames // 2)  # the arm set's goals fully on
    qtbot.wait(50)
    assert view.antialiasing
    drawn(qtbot, view, SAMPLES)  # a still frame: anti-aliased
    assert view.format().samples() <= 1  # by the view's own framebuffer, not the window's
    at = view.project_clip_points(scene.goal_world(w.doc, 1, 0)[None])[0]  # the wrist goal
    mouse(view, "press", at)
    assert view.antialiasing  # a press alone changes nothing
    for i in range(1, 4):
        mouse(view, "move", at + i * np.array([9.0, -6.0]))
    assert not view.antialiasing  # the drag is live: frames skip the multisampling
    drawn(qtbot, view, 0)
    qtbot.waitUntil(lambda: view.antialiasing, timeout=STILL_MS + 2000)  # the mouse at rest
    drawn(qtbot, view, SAMPLES)
    mouse(view, "move", at + np.array([40.0, -20.0]))
    assert not view.antialiasing
    mouse(view, "release", at + np.array([40.0, -20.0]))
    assert view.antialiasing  # the frame after the release is anti-aliased again
    drawn(qtbot, view, SAMPLES)
    # a picture taken during a drag is anti-aliased all the same
    mouse(view, "press", at + np.array([40.0, -20.0]))
    mouse(view, "move", at + np.array([60.0, -20.0]))
    assert not view.antialiasing
    view.grabFramebuffer()
    assert view.last_frame_samples == SAMPLES and not view.antialiasing
    mouse(view, "release", at + np.array([60.0, -20.0]))
    wait_solved(qtbot, w)


def test_the_still_frame_has_smooth_edges_and_the_live_one_hard_edges(window, qtbot):
    """What the multisampling is for: pixels between a bone's colour and the background."""
    w, view = window, window.view
    w.doc.set_frame(w.doc.n_frames // 2)
    qtbot.wait(50)
    still = rgb(view.grabFramebuffer())
    view._live = True  # as during a drag: the frame drawn into the window directly
    try:
        view.makeCurrent()
        view.paintGL()
        live = rgb(QOpenGLWindow.grabFramebuffer(view))
    finally:
        view._live = False
    assert still.shape == live.shape

    def colours(img: np.ndarray) -> int:
        return len(np.unique(img.reshape(-1, 3), axis=0))

    assert colours(still) > 1.5 * colours(live), (colours(still), colours(live))
