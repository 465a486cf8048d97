"""What one frame of a GL view costs to reach the screen, by how the view sits in its window:

    xvfb-run -a -s "-screen 0 1280x1024x24" env QT_QPA_PLATFORM=xcb \\
        .venv/bin/python benchmarks/bench_compose.py [--sizes 1280x800,700x500] [--repeats 40]

A `QOpenGLWidget` (pyqtgraph's `GLViewWidget`, the editor's 3D view until issue 7) makes Qt
compose the whole top-level window with OpenGL on every frame of the view, and under software
GL (Mesa's llvmpipe, as on Xvfb) that composition grows with the window's size. The other way,
the editor's now (`SkeletonView`), is a `QOpenGLWindow` (the same pyqtgraph mixin,
`GLViewMixin`) put in the window by `QWidget.createWindowContainer`: a native child window that
swaps on its own, the rest of the window staying raster. This script builds both in a window
like the editor's (a list, the view, a text panel side by side; a grid, 40 points and lines in
the view), asks the view for 40 new frames, and prints the median and least time from
`update()` to the view's `frameSwapped`.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
import pyqtgraph.opengl as gl
from pyqtgraph.opengl.GLViewWidget import GLViewMixin
from PySide6.QtCore import QCoreApplication, Qt
from PySide6.QtOpenGL import QOpenGLWindow
from PySide6.QtWidgets import QApplication, QListWidget, QMainWindow, QSplitter, QTextEdit, QWidget


class GLViewWindow(GLViewMixin, QOpenGLWindow):
    """pyqtgraph's GL view as a QOpenGLWindow."""


def frame_times(app: QApplication, mode: str, size: tuple[int, int], repeats: int) -> list[float]:
    """ms from update() to frameSwapped for `repeats` frames of a view embedded as `mode`
    ("widget" or "window") in a main window of `size` (width, height)."""
    w = QMainWindow()
    w.resize(*size)
    split = QSplitter()
    if mode == "widget":
        view = gl.GLViewWidget()
        holder = view
    else:
        view = GLViewWindow()
        holder = QWidget.createWindowContainer(view)
    text = QTextEdit()
    text.setText("text " * 400)
    for part in (QListWidget(), holder, text):
        split.addWidget(part)
    split.setSizes([size[0] // 4, size[0] // 2, size[0] // 4])
    w.setCentralWidget(split)
    rng = np.random.default_rng(0)
    points = gl.GLScatterPlotItem(pos=rng.random((40, 3)), size=10)
    lines = gl.GLLinePlotItem(pos=rng.random((40, 3)), mode="lines")
    for item in (gl.GLGridItem(), points, lines):
        view.addItem(item)
    w.show()
    for _ in range(50):  # shown, exposed, first frames drawn
        app.processEvents()
        time.sleep(0.01)
    asked: list[float] = []
    times: list[float] = []
    view.frameSwapped.connect(lambda: asked and times.append(time.perf_counter() - asked.pop()))
    for _ in range(repeats):
        pos = rng.random((40, 3))
        points.setData(pos=pos)
        lines.setData(pos=pos)
        asked.append(time.perf_counter())
        view.update()
        t0 = time.perf_counter()
        while asked and time.perf_counter() - t0 < 2.0:
            app.processEvents()
    w.close()
    return [1e3 * t for t in times]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1280x800,700x500", help="main window sizes, WxH,...")
    p.add_argument("--repeats", type=int, default=40)
    args = p.parse_args()
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    for size in sizes:
        for mode in ("widget", "window"):  # one after the other, at the same load
            ms = frame_times(app, mode, size, args.repeats)
            print(
                f"window {size[0]}x{size[1]}, view as a QOpenGL{mode.capitalize()}: update -> "
                f"swapped median {statistics.median(ms):.1f} ms, least {min(ms):.1f} (n={len(ms)})"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
