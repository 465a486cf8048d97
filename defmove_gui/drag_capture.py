"""Record the editor while a goal is dragged, then the edit played back, as an animated PNG:
`python -m defmove_gui.drag_capture OUT.png`.

Drives the real window on the demo as an animator would: presses on the left elbow's goal
marker at a frame inside the goal's hold, moves the mouse along an arc (each move waits until
the pose solved for it is on screen, so every picture shows the body following the hand), lets
go, waits for the range to be re-solved, then steps through the edited frames around the hold.
Needs a display with OpenGL (under CI: `xvfb-run -a -s "-screen 0 1600x1000x24" env
QT_QPA_PLATFORM=xcb python -m defmove_gui.drag_capture docs/drag.png`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from PySide6.QtCore import QCoreApplication, QEvent, QPointF, Qt
from PySide6.QtGui import QImage, QMouseEvent
from PySide6.QtWidgets import QApplication

ELBOW = 2  # the demo set's constraints: the two feet, the left elbow, the left wrist
DRAG_FRAME = 270  # inside the elbow goal's hold (2.0-2.5 s at 120 fps)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("output", help="animated PNG to write")
    p.add_argument("--moves", type=int, default=24, help="mouse moves along the arc")
    p.add_argument("--radius", type=float, default=60.0, help="the arc's radius, pixels")
    p.add_argument("--width", type=int, default=320, help="width of the pictures, pixels")
    args = p.parse_args(argv)
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])

    from defmove_gui import app as editor
    from defmove_gui import scene
    from defmove_gui.settings import Settings

    with tempfile.TemporaryDirectory() as tmp:
        w, ok = editor.open_window(
            editor.parse_args(["--no-play"]), Settings(str(Path(tmp) / "settings.ini"))
        )
        if not ok:
            return 1
        w.resize(1400, 860)
        w.show()
        doc, view = w.doc, w.view
        wait_until(app, lambda: w.solver.is_ready and not w.solver.busy, 600)
        doc.set_frame(DRAG_FRAME)
        doc.select(constraint=ELBOW, goal=0, joint=doc.bound.constraints[ELBOW].effector)
        st = scene.view_state(doc)
        view.frame_character(np.concatenate([st.pose, st.end_sites]))
        view.opts["distance"] *= 0.85  # closer: the arm's motion reads at a small size
        view.update()
        settle(app, 0.5)
        frames: list[QImage] = []

        def shoot() -> None:
            settle(app, 0.05)
            frames.append(view.grabFramebuffer())

        shoot()
        xy = view.project_clip_points(scene.goal_world(doc, ELBOW, 0)[None])[0]
        left = Qt.MouseButton.LeftButton
        send_mouse(view, QEvent.Type.MouseButtonPress, xy, left)
        for t in np.linspace(
            np.pi / args.moves, np.pi, args.moves
        ):  # the first past Qt's threshold
            at = xy + args.radius * np.array([np.sin(t), -(1.0 - np.cos(t)) / 2.0])
            rev = doc.revision
            send_mouse(view, QEvent.Type.MouseMove, at, left)
            wait_until(app, lambda r=rev: doc.revision > r, 5)
            # The pose solved for this move handed to the view (the drag's preview).
            wait_until(app, lambda r=doc.revision: previewed(w.solver) >= r, 5)
            shoot()
        send_mouse(view, QEvent.Type.MouseButtonRelease, at, Qt.MouseButton.NoButton)
        wait_until(app, lambda: not w.solver.busy and not doc.pending.any(), 60)
        for f in range(180, 361, 6):  # the edited motion around the hold, played back
            doc.set_frame(f)
            shoot()
        w.undo_stack.setClean()
        w.solver.shutdown()
        w.close()
    save_animation(frames, Path(args.output), args.width)
    return 0


def previewed(solver) -> int:
    """The document revision of the newest preview shown (-1: none yet)."""
    last = solver.last_preview
    return -1 if last is None else last.request.revision


def save_animation(frames: list[QImage], path: Path, width: int) -> None:
    """The pictures as an animated PNG (80 ms a picture, looping): the middle 60 % of the view
    (where the framed character stands), scaled to `width`, in one 48-colour palette (a few
    hundred kilobytes instead of megabytes)."""
    from PIL import Image

    images = []
    for q in frames:
        q = q.convertToFormat(QImage.Format.Format_RGB888)
        h, w = q.height(), q.width()
        buf = np.frombuffer(q.constBits(), dtype=np.uint8).reshape(h, q.bytesPerLine())
        rgb = np.ascontiguousarray(buf[:, : 3 * w].reshape(h, w, 3)[:, w // 5 : w - w // 5])
        img = Image.fromarray(rgb)
        size = (width, round(img.height * width / img.width))
        images.append(img.resize(size, Image.Resampling.LANCZOS))
    sample = Image.new("RGB", (size[0], size[1] * 3))  # one palette from the drag and playback
    for k, im in enumerate((images[0], images[len(images) // 3], images[-1])):
        sample.paste(im, (0, k * size[1]))
    palette = sample.quantize(colors=48)
    images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=80, loop=0)


def send_mouse(widget, kind: QEvent.Type, xy, buttons) -> None:
    """A mouse event of `kind` at `xy` (widget pixels) with `buttons` held, sent to `widget`."""
    pos = QPointF(float(xy[0]), float(xy[1]))
    button = Qt.MouseButton.NoButton if kind == QEvent.Type.MouseMove else Qt.MouseButton.LeftButton
    ev = QMouseEvent(
        kind, pos, widget.mapToGlobal(pos), button, buttons, Qt.KeyboardModifier.NoModifier
    )
    QApplication.sendEvent(widget, ev)


def wait_until(app: QApplication, condition: Callable[[], bool], timeout: float = 30.0) -> None:
    """Run the event loop until `condition()` holds (TimeoutError after `timeout` s)."""
    deadline = time.perf_counter() + timeout
    while not condition():
        if time.perf_counter() > deadline:
            raise TimeoutError("the editor did not get there in time")
        app.processEvents()
        time.sleep(0.0005)


def settle(app: QApplication, seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        app.processEvents()
        time.sleep(0.005)


if __name__ == "__main__":
    sys.exit(main())
