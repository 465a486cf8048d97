"""Starting the editor: the bundled demo, playing; a clip and set from the command line."""

from __future__ import annotations

import numpy as np
import pytest

from defmove_gui import app
from defmove_gui.main_window import MainWindow
from defmove_resources import resource_path
from tests.gui.conftest import _quiet_close, wait_solved


@pytest.fixture
def started(qtbot, settings):
    windows = []

    def start(argv):
        w, ok = app.open_window(app.parse_args(argv), settings)
        qtbot.addWidget(w, before_close_func=_quiet_close)
        w.show()
        windows.append(w)
        return w, ok

    return start


def test_no_argument_opens_the_demo_playing(started, qtbot):
    w, ok = started([])
    assert ok and w.errors_shown == []
    assert w.doc.clip_path == str(resource_path("demo_dance.bvh"))
    assert w.doc.set_path == str(resource_path("demo_constraints.json"))
    assert w.windowTitle() == "demo_dance.bvh — demo_constraints.json — DefMove"
    cs = w.doc.cset.constraints
    assert len(cs) >= 2 and len({c.priority for c in cs}) >= 2  # a two-level (or more) edit
    assert w.status.set_label.text().startswith(f"{len(cs)} constraints, ")
    assert w.status.units_label.text() == "cm · y-up"
    qtbot.waitUntil(lambda: w.timeline.transport.playing, timeout=3000)
    f0 = w.doc.frame
    qtbot.waitUntil(lambda: w.doc.frame != f0, timeout=3000)
    w.timeline.transport.stop()
    wait_solved(qtbot, w)
    # the demo really edits the motion
    assert not np.allclose(w.doc.edited_channels, w.doc.clip.channels)
    assert w.panel.list.count() == len(cs) and len(w.timeline.rows) >= 1


def test_a_clip_and_a_set_from_the_command_line(started, qtbot, clip_path, set_path):
    w, ok = started([str(clip_path), str(set_path), "--no-play"])
    assert ok and w.doc.clip_path == str(clip_path) and w.doc.set_path == str(set_path)
    assert not w.timeline.transport.playing
    wait_solved(qtbot, w)


def test_a_bad_command_line_file_leaves_an_empty_editor_with_the_error(started, tmp_path):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT hip\n{\n")
    w, ok = started([str(bad)])
    assert not ok and w.doc.clip is None
    assert str(bad) in w.errors_shown[0][1]
    assert w.windowTitle() == "no clip — untitled set — DefMove"


def test_quick_start_shows_the_five_steps(window):
    assert isinstance(window, MainWindow)
    window.menus.quick_start_action.trigger()
    html = window.quick_start_page.toHtml()
    assert window.quick_start_page.isVisible()
    assert html.count("<li") == 5 and "Ctrl+K" in html and "Ctrl+G" in html
    window.quick_start_page.close()


def test_every_control_has_a_tooltip(window):
    from PySide6.QtWidgets import (
        QAbstractButton,
        QAbstractSpinBox,
        QComboBox,
        QLineEdit,
        QListWidget,
        QTableWidget,
        QTreeWidget,
    )

    editors = (QAbstractSpinBox, QComboBox)  # a line edit inside one is part of that control
    kinds = (QAbstractButton, *editors, QLineEdit, QListWidget, QTableWidget, QTreeWidget)
    missing = []
    for panel in (window.panel, window.timeline, window.tree):
        widgets = {id(x): x for kind in kinds for x in panel.findChildren(kind)}.values()
        for widget in widgets:
            parent = widget.parent()
            # the line edit inside a spin box or combo box is part of that control
            if isinstance(parent, editors):
                continue
            if type(widget) is QAbstractButton:  # a table's corner button: Qt's own
                continue
            if not widget.toolTip():
                text = widget.text() if hasattr(widget, "text") else ""
                missing.append(f"{type(widget).__name__} {text!r}")
    assert missing == []


def test_a_first_start_shows_the_docks_at_their_default_widths(started, qtbot):
    from defmove_gui.main_window import PANEL_WIDTH, TREE_WIDTH

    w, _ = started(["--no-play"])
    qtbot.waitExposed(w)
    # The default window is wide enough for both docks at their default widths; nothing in the
    # timeline row (its long hint) may squeeze them.
    qtbot.waitUntil(lambda: w.panel_dock.width() >= PANEL_WIDTH - 2, timeout=3000)
    assert w.tree_dock.width() >= TREE_WIDTH - 2
