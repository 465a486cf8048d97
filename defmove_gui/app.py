"""`defmove-gui [CLIP.bvh] [SET.json]`: start the editor (the bundled demo with no argument)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from PySide6.QtCore import QCoreApplication, Qt, QTimer
from PySide6.QtWidgets import QApplication

from defmove_resources import resource_path

DEMO_CLIP = "demo_dance.bvh"
DEMO_SET = "demo_constraints.json"


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="defmove-gui",
        description="DefMove editor: edit a motion clip with prioritized IK constraints. With "
        "no argument it opens the bundled demo (a dance with an arm edit), playing.",
    )
    p.add_argument("clip", nargs="?", help="BVH clip to open")
    p.add_argument("set", nargs="?", help="constraint set (JSON) to load onto the clip")
    p.add_argument(
        "--clip-units",
        default="auto",
        choices=["auto", "m", "cm", "mm", "in"],
        help="the clip's length unit when detection guesses wrong",
    )
    p.add_argument("--no-play", action="store_true", help="do not start playing the demo")
    return p.parse_args(argv)


def open_window(args: argparse.Namespace, settings=None):
    """The themed main window with the requested clip and set (or the demo) loaded; returns
    (window, loaded). A bad file leaves the window empty with the error shown."""
    from defmove_gui.main_window import MainWindow
    from defmove_gui.theme import apply_theme

    apply_theme(QApplication.instance())
    window = MainWindow(settings)
    if args.clip_units != "auto":
        window.doc.clip_units_override = args.clip_units
    if args.clip is None:
        ok = window.files.load(resource_path(DEMO_CLIP), resource_path(DEMO_SET))
        if ok and not args.no_play:
            # the demo plays, so a newcomer sees the edit at once
            QTimer.singleShot(300, window.timeline.transport.play)
    else:
        ok = window.files.load(args.clip, args.set)
    return window, ok


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    # pyqtgraph shares shader programs between GL views: contexts must be shared, and this
    # attribute only counts before the QApplication exists.
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    app.setApplicationName("defmove-gui")
    app.setOrganizationName("DefMove")
    window, _ok = open_window(args)
    if window.settings.geometry() is None:
        window.showMaximized()  # a first start: the 3D view gets the room (else as last left)
    else:
        window.show()
    return int(app.exec())


if __name__ == "__main__":
    sys.exit(main())
