"""scripts/bundle --check: a PNG the bundle's `defmove-gui --smoke-test` wrote is not blank.

    python packaging/check_png.py SHOT.png

Independent of the smoke test's own check of the 3D view: the saved window must be a real PNG
with many colours and no single colour covering nearly all of it. Prints one line; status 1 if
blank.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np
from PySide6.QtGui import QGuiApplication, QImage


def main(path: str) -> int:
    _app = QGuiApplication.instance() or QGuiApplication([])
    img = QImage(path)
    if img.isNull():
        print(f"{path}: not an image")
        return 1
    img = img.convertToFormat(QImage.Format.Format_RGB32)
    w, h = img.width(), img.height()
    px = np.frombuffer(img.constBits(), np.uint32, count=w * h).copy()
    _values, counts = np.unique(px, return_counts=True)
    top = counts.max() / px.size
    line = f"{w}x{h} PNG, {counts.size} colours, the commonest on {100 * top:.0f} %"
    if counts.size < 50 or top > 0.95:
        print(f"blank: {line}")
        return 1
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
