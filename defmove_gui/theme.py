"""A clean dark theme: Qt's Fusion style with a dark palette and a few quiet touches."""

from __future__ import annotations

from PySide6.QtGui import QColor, QPalette
from PySide6.QtWidgets import QApplication

WINDOW = QColor(43, 44, 48)
BASE = QColor(33, 34, 37)
ALT_BASE = QColor(48, 50, 55)
TEXT = QColor(222, 224, 228)
DIM_TEXT = QColor(128, 132, 140)
BUTTON = QColor(56, 58, 63)
HIGHLIGHT = QColor(61, 126, 214)

STYLE_SHEET = """
QToolTip { color: #e6e7ea; background-color: #2b2c30; border: 1px solid #4a4d55; padding: 4px; }
QGroupBox { border: 1px solid #3d3f45; border-radius: 4px; margin-top: 14px; padding-top: 4px; }
QGroupBox::title { subcontrol-origin: margin; left: 8px; padding: 0 3px; color: #aeb3bc; }
QDockWidget::title { background: #313236; padding: 4px 6px; }
QStatusBar QLabel { padding: 0 6px; }
QProgressBar { border: 1px solid #4a4d55; border-radius: 3px; text-align: center;
               background: #26272a; max-height: 14px; }
QProgressBar::chunk { background-color: #3d7ed6; }
"""


def dark_palette() -> QPalette:
    p = QPalette()
    roles = QPalette.ColorRole
    p.setColor(roles.Window, WINDOW)
    p.setColor(roles.WindowText, TEXT)
    p.setColor(roles.Base, BASE)
    p.setColor(roles.AlternateBase, ALT_BASE)
    p.setColor(roles.ToolTipBase, WINDOW)
    p.setColor(roles.ToolTipText, TEXT)
    p.setColor(roles.PlaceholderText, DIM_TEXT)
    p.setColor(roles.Text, TEXT)
    p.setColor(roles.Button, BUTTON)
    p.setColor(roles.ButtonText, TEXT)
    p.setColor(roles.BrightText, QColor(255, 90, 90))
    p.setColor(roles.Link, QColor(110, 170, 255))
    p.setColor(roles.Highlight, HIGHLIGHT)
    p.setColor(roles.HighlightedText, QColor(255, 255, 255))
    disabled = QPalette.ColorGroup.Disabled
    for role in (roles.WindowText, roles.Text, roles.ButtonText):
        p.setColor(disabled, role, DIM_TEXT)
    p.setColor(disabled, roles.Base, WINDOW)
    return p


def apply_theme(app: QApplication) -> None:
    """Fusion + the dark palette + the style sheet, on the whole application."""
    app.setStyle("Fusion")
    app.setPalette(dark_palette())
    app.setStyleSheet(STYLE_SHEET)
