"""The Help › Quick start page: the five steps of a first edit, in a normal dialog."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QDialog, QDialogButtonBox, QTextBrowser, QVBoxLayout, QWidget

QUICK_START_HTML = """
<h2>Quick start: your first edit in five steps</h2>
<ol>
<li><b>Open a clip.</b> Drag a <code>.bvh</code> file onto the window (or File › Open clip…,
Ctrl+O). The demo dance opens when you start DefMove with no file.</li>
<li><b>Hold the feet, pick the joint to move.</b> On a clip with no constraints, click
<b>Hold both feet</b> in the bar over the view (one undo step): the feet keep their paths while
you edit. Then click the joint in the 3D view or in the Skeleton tree and press <b>Ctrl+K</b>:
the new constraint moves its own limb (an arm up to the clavicle, a leg up to the hip, the spine
and head from the root), as the inspector's <i>recruit</i> shows. Its priority (P1 is the most
important) decides who wins when two constraints cannot both be met.</li>
<li><b>Add a goal.</b> Scrub the timeline to the moment that matters and press <b>Ctrl+G</b>: a
goal appears at the effector's current position, fully on around that frame.</li>
<li><b>Move it.</b> Drag the goal marker in the view (hold X, Y or Z to stay on one axis) or
type exact values in the inspector. Drag the four handles of its timeline row to set when it
eases in (t0→t1), holds (t1→t2) and lets go (t2→t3), or drag the row's bar to shift all four;
Esc during a drag puts things back as they were. The clip re-solves as you go; the error
plot shows where a lower priority gives way.</li>
<li><b>Keep it.</b> File › Save constraint set (Ctrl+S) keeps the edit to reapply on other clips
(<code>defmove apply CLIP.bvh SET.json -o OUT.bvh</code> gives the same result), File › Export
clip (Ctrl+E) writes the edited BVH, or glTF (.glb, .gltf). Ctrl+Z / Ctrl+Shift+Z undo and
redo every step.</li>
</ol>
<p><b>View:</b> orbit with Alt+left or right drag, pan with the middle button, zoom with the
wheel; <b>F</b> frames the character. A clip lying down or the wrong size? Click the units in
the status bar (e.g. <i>cm · y-up</i>) or View › Clip up axis and units to set them; DefMove
remembers the choice for that file. <b>Timeline:</b> Space plays, ←/→ step (Shift: ten
frames), Home/End jump to the ends.</p>
"""

ABOUT_TEXT = (
    "DefMove edits motion-capture clips with prioritized inverse kinematics (after Boulic et "
    "al.): set goals on joints, rank them, and the rest of the motion keeps its life."
)


class QuickStartDialog(QDialog):
    """The quick start page as a non-modal dialog with a Close button; Escape closes it."""

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self.setWindowTitle("DefMove — Quick start")
        self.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        layout = QVBoxLayout(self)
        self.browser = QTextBrowser(self)
        self.browser.setOpenExternalLinks(True)
        self.browser.setHtml(QUICK_START_HTML)
        layout.addWidget(self.browser)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Close, self)
        buttons.rejected.connect(self.reject)
        layout.addWidget(buttons)
        self.close_button = buttons.button(QDialogButtonBox.StandardButton.Close)
        self.resize(640, 560)

    def toHtml(self) -> str:  # noqa: N802 - as QTextBrowser's, which this dialog replaced
        return self.browser.toHtml()


def show_quick_start(parent: QWidget) -> QuickStartDialog:
    """Open the quick start page (or bring the open one forward)."""
    page = getattr(parent, "quick_start_page", None)
    try:
        if page is not None and page.isVisible():
            page.raise_()
            page.activateWindow()
            return page
    except RuntimeError:  # closed and deleted
        pass
    page = QuickStartDialog(parent)
    page.show()
    return page
