"""`defmove-gui --smoke-test PNG [CLIP.bvh] [SET.json]`: does this install draw?

Opens the files given (the demo without any, not playing) with a fresh settings file (the user's
recent files and layout are neither used nor changed), waits until every frame is solved, draws
one frame, saves the window to PNG, checks the 3D view drew the character (not one flat colour)
and quits: status 0 when it did, 1 when a file did not open, solving did not finish, or the view
came back blank (no OpenGL: `QT_QPA_PLATFORM=offscreen`, or a broken GL driver). One line on
stdout says what was opened and drawn. `scripts/bundle --check` runs it on the built bundle.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from PySide6.QtCore import QTimer
from PySide6.QtGui import QImage
from PySide6.QtWidgets import QApplication

SOLVE_TIMEOUT_S = 600.0  # a bundle's first start compiles the kernels (a minute; more on CI)
MIN_DRAWN = 0.002  # the share of the 3D view's pixels that must differ from its background


def image_array(image: QImage) -> np.ndarray:
    """(H, W, 4) uint8 of a QImage (converted to RGBA8888)."""
    img = image.convertToFormat(QImage.Format.Format_RGBA8888)
    h, w = img.height(), img.width()
    buf = np.frombuffer(img.constBits(), np.uint8, count=img.sizeInBytes())
    return buf.reshape(h, img.bytesPerLine())[:, : 4 * w].reshape(h, w, 4).copy()


def drawn_share(image: QImage) -> tuple[float, int]:
    """(share of pixels unlike the most common colour, number of distinct colours)."""
    px = image_array(image)[..., :3].reshape(-1, 3)
    if px.size == 0:
        return 0.0, 0
    keys = (px[:, 0].astype(np.int64) << 16) | (px[:, 1].astype(np.int64) << 8) | px[:, 2]
    values, counts = np.unique(keys, return_counts=True)
    return 1.0 - counts.max() / keys.size, int(values.size)


def run(app: QApplication, args: argparse.Namespace) -> int:
    from defmove_gui import app as editor
    from defmove_gui.settings import Settings
    from defmove_gui.viewport.skeleton_view import grab_window

    out = Path(args.smoke_test)
    args.no_play = True
    with tempfile.TemporaryDirectory() as tmp:
        w, ok = editor.open_window(args, Settings(str(Path(tmp) / "settings.ini")))
        w.resize(1200, 800)
        w.show()
        if not ok:
            print(f"smoke: FAIL: nothing opened: {w.errors_shown}", flush=True)
            w.close()
            return 1
        result: dict[str, object] = {}
        start = time.monotonic()

        def shoot() -> None:
            if w.solver.busy or w.doc.pending.any():
                if time.monotonic() - start > SOLVE_TIMEOUT_S:
                    result["error"] = f"solving did not finish in {SOLVE_TIMEOUT_S:.0f} s"
                    app.quit()
                    return
                QTimer.singleShot(200, shoot)
                return
            w.doc.set_frame(w.doc.n_frames // 2)
            w.view.update()
            QTimer.singleShot(500, grab)

        def grab() -> None:
            result["solved_s"] = time.monotonic() - start
            result["view"] = w.view.grabFramebuffer()
            result["saved"] = grab_window(w, w.view).save(str(out))
            app.quit()

        QTimer.singleShot(300, shoot)
        app.exec()
        doc = w.doc
        clip, cset = Path(doc.clip_path or "?").name, Path(doc.set_path or "no set").name
        w.undo_stack.setClean()
        w.solver.shutdown()
        w.close()
    if "error" in result:
        print(f"smoke: FAIL: {clip} + {cset}: {result['error']}", flush=True)
        return 1
    share, colours = drawn_share(result["view"])
    size = f"{result['view'].width()}x{result['view'].height()}"
    line = (
        f"{clip} + {cset}: {doc.n_frames} frames solved in {result['solved_s']:.1f} s, "
        f"3D view {size}: {100 * share:.1f} % drawn, {colours} colours; window saved to {out}"
    )
    if not result["saved"]:
        print(f"smoke: FAIL: cannot write {out}; {line}", flush=True)
        return 1
    if share < MIN_DRAWN or colours < 3:
        print(f"smoke: FAIL: the 3D view is blank: {line}", flush=True)
        return 1
    print(f"smoke: ok: {line}", flush=True)
    return 0
