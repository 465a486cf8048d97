"""How long the 3D view takes to draw one frame of the demo, under whatever GL there is.

    xvfb-run -a -s "-screen 0 1280x1024x24" env QT_QPA_PLATFORM=xcb \\
        .venv/bin/python benchmarks/bench_view_paint.py [--size 1280x800] [--repeats 60]

The editor window with the bundled demo (its arm edit selected, so trajectories and goals are
drawn), at the given window size; each repeat moves to the next frame (new pose uploaded, as in
playback) and times `paintGL` to a `glFinish`, i.e. the drawing itself, in milliseconds: wall
time (median and least) and the process's CPU time over all its threads (Mesa's llvmpipe
rasterises on threads of its own), which is the cost that still means something on a machine
shared with other work.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from PySide6.QtCore import QCoreApplication, Qt
from PySide6.QtWidgets import QApplication


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", default="1280x800")
    p.add_argument("--repeats", type=int, default=60)
    p.add_argument(
        "--same-camera",
        action="store_true",
        help="put the camera at a fixed place (distance 400 from the first frame's root, the "
        "default angles) instead of the editor's own framing, to compare versions of the "
        "drawing at equal picture sizes",
    )
    args = p.parse_args()
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    from OpenGL import GL

    from defmove_gui import app as editor
    from defmove_gui.settings import Settings

    print(f"code from {Path(editor.__file__).parent}")

    with tempfile.TemporaryDirectory() as tmp:
        w, ok = editor.open_window(
            editor.parse_args(["--no-play"]), Settings(str(Path(tmp) / "settings.ini"))
        )
        if not ok:
            return 1
        width, height = (int(x) for x in args.size.split("x"))
        w.showNormal()
        w.resize(width, height)
        w.show()
        doc = w.doc
        doc.select(constraint=0, goal=0, joint=doc.bound.constraints[0].effector)
        deadline = time.monotonic() + 120
        while (w.solver.busy or doc.pending.any()) and time.monotonic() < deadline:
            app.processEvents()
            time.sleep(0.01)
        for _ in range(20):
            app.processEvents()
        view = w.view
        if args.same_camera:
            from PySide6.QtGui import QVector3D

            root = view._to_display(doc.original_pose.p_world[0, :1])[0]
            view.setCameraPosition(
                pos=QVector3D(*root.tolist()), distance=400.0, elevation=12.0, azimuth=-60.0
            )
            view._keep_framed = False
        times, cpu = [], []
        for i in range(args.repeats + 5):
            doc.set_frame((200 + i) % doc.n_frames)
            w.view_link.refresh_view()
            view.makeCurrent()
            t0, c0 = time.perf_counter(), time.process_time()
            view.paintGL()
            GL.glFinish()
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            view.doneCurrent()
            if i >= 5:  # the first few warm caches and compile shaders
                times.append(dt * 1000)
                cpu.append(dc * 1000)
        times.sort()
        print(
            f"view {view.width()}x{view.height()} px: paint median {statistics.median(times):.1f}"
            f" ms (min {times[0]:.1f}), CPU of all threads median {statistics.median(cpu):.1f} ms"
            f" over {len(times)} frames"
        )
        w.undo_stack.setClean()
        w.solver.shutdown()
        w.view_link.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
