"""Save a picture of the editor editing the demo: `python -m defmove_gui.screenshot OUT.png`.

Needs a display with OpenGL (under CI: `xvfb-run -a -s "-screen 0 1920x1200x24" env
QT_QPA_PLATFORM=xcb python -m defmove_gui.screenshot docs/screenshot.png`). The demo is shown
at a frame where its arm goals are fully on, the left wrist (the lowest priority) selected, once
every frame is solved. With `--v2` (docs/v2_demo.png) the dance is shown with the second demo
set, `resources/demo_v2.json` (orientation, aim and centre of mass), where the palm, wrist-height
and look-at goals are fully on, the palm's orientation goal selected (its rotate gizmo shown).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PySide6.QtCore import QCoreApplication, Qt, QTimer
from PySide6.QtWidgets import QApplication

from defmove_resources import resource_path

# (frame, constraint selected, camera zoom) of each picture
DEMO_VIEW = (265, "left wrist", 0.93)
V2_VIEW = (372, "left palm flat", 0.86)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("output", help="PNG file to write")
    p.add_argument("--v2", action="store_true", help="the second demo set (demo_v2.json)")
    p.add_argument("--frame", type=int, default=None, help="frame of the demo to show")
    p.add_argument("--constraint", default=None, help="constraint to select")
    p.add_argument("--size", default="1600x1000", help="window size, WIDTHxHEIGHT")
    p.add_argument("--zoom", type=float, default=None, help="camera distance factor")
    args = p.parse_args(argv)
    frame, constraint, zoom = V2_VIEW if args.v2 else DEMO_VIEW
    args.frame = frame if args.frame is None else args.frame
    args.constraint = constraint if args.constraint is None else args.constraint
    args.zoom = zoom if args.zoom is None else args.zoom
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])

    from defmove_gui import app as editor
    from defmove_gui import scene
    from defmove_gui.settings import Settings
    from defmove_gui.viewport.skeleton_view import grab_window

    with tempfile.TemporaryDirectory() as tmp:
        # a fresh settings file: the default layout, not the user's
        files = [str(resource_path(editor.DEMO_CLIP)), str(resource_path("demo_v2.json"))]
        w, ok = editor.open_window(
            editor.parse_args([*(files if args.v2 else []), "--no-play"]),
            Settings(str(Path(tmp) / "settings.ini")),
        )
        if not ok:
            return 1
        width, height = (int(x) for x in args.size.split("x"))
        w.resize(width, height)
        w.show()
        doc = w.doc
        doc.set_frame(args.frame)
        names = [c.name for c in doc.cset.constraints]
        k = names.index(args.constraint) if args.constraint in names else 0
        doc.select(constraint=k, goal=0, joint=doc.bound.constraints[k].effector)

        def frame_view() -> None:
            st = scene.view_state(doc)
            pts = [st.pose, st.end_sites] + [m.position[None] for m in st.markers]
            w.view.frame_character(np.concatenate(pts))
            w.view.opts["distance"] *= args.zoom
            w.view.update()

        def shoot() -> None:
            if w.solver.busy or doc.pending.any():
                QTimer.singleShot(200, shoot)
                return
            frame_view()
            QTimer.singleShot(500, lambda: (grab_window(w, w.view).save(args.output), app.quit()))

        QTimer.singleShot(800, shoot)
        app.exec()
        w.undo_stack.setClean()
        w.solver.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
