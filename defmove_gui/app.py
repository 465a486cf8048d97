"""`defmove-gui [CLIP.bvh] [SET.json]`: start the editor (the bundled demo with no argument).

The clip and the set may come in either order, and a set may come alone (`launch_files`: it opens
on the clip beside it, a recent clip or the demo, the first it fits). `--install-desktop` and
`--uninstall-desktop` (`desktop`) and `--smoke-test PNG` (`smoke`) do their job and quit.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from PySide6.QtCore import QCoreApplication, Qt, QTimer
from PySide6.QtWidgets import QApplication

from defmove_gui.launch_files import open_lone_set, sort_files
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
    p.add_argument(
        "set",
        nargs="?",
        help="constraint set (JSON) to load onto the clip; alone, it opens on the clip beside "
        "it (NAME.bvh for NAME.defmove.json), else a recent clip or the demo that it fits",
    )
    p.add_argument(
        "--clip-units",
        default="auto",
        choices=["auto", "m", "cm", "mm", "in"],
        help="the clip's length unit when detection guesses wrong",
    )
    p.add_argument("--no-play", action="store_true", help="do not start playing the demo")
    desk = p.add_mutually_exclusive_group()
    desk.add_argument(
        "--install-desktop",
        action="store_true",
        help="Linux: add the editor to the desktop's menus, with its icon, as the application "
        "for BVH clips and *.defmove.json sets (under $XDG_DATA_HOME or ~/.local/share), and quit",
    )
    desk.add_argument(
        "--uninstall-desktop",
        action="store_true",
        help="remove what --install-desktop wrote, and quit",
    )
    p.add_argument(
        "--smoke-test",
        metavar="PNG",
        help="open the files (or the demo), solve, draw one frame, save the window to PNG and "
        "quit: status 0 when it drew (a check of an install or a bundle)",
    )
    args = p.parse_args(argv)
    args.clip, args.set = sort_files(args.clip, args.set)
    return args


def open_window(args: argparse.Namespace, settings=None):
    """The themed main window with the requested clip and set (or the demo) loaded; returns
    (window, loaded). A bad file leaves the window empty with the error shown."""
    from defmove_gui.main_window import MainWindow
    from defmove_gui.theme import apply_theme

    apply_theme(QApplication.instance())
    window = MainWindow(settings)
    if args.clip_units != "auto":
        window.doc.clip_units_override = args.clip_units
    if args.clip is None and args.set is None:
        ok = window.files.load(resource_path(DEMO_CLIP), resource_path(DEMO_SET))
        if ok and not args.no_play:
            # the demo plays, so a newcomer sees the edit at once
            QTimer.singleShot(300, window.timeline.transport.play)
    elif args.clip is None:
        ok = open_lone_set(window, args.set)  # a double-click on NAME.defmove.json
    else:
        ok = window.files.load(args.clip, args.set)
    return window, ok


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.install_desktop or args.uninstall_desktop:
        from defmove_gui import desktop

        return desktop.main_install(uninstalling=args.uninstall_desktop)
    # pyqtgraph shares shader programs between GL views: contexts must be shared, and this
    # attribute only counts before the QApplication exists.
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    app.setApplicationName("defmove-gui")
    app.setOrganizationName("DefMove")
    if args.smoke_test:
        from defmove_gui import smoke

        return smoke.run(app, args)
    window, _ok = open_window(args)
    if window.settings.geometry() is None:
        window.showMaximized()  # a first start: the 3D view gets the room (else as last left)
    else:
        window.show()
    return int(app.exec())


if __name__ == "__main__":
    sys.exit(main())
