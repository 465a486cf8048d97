"""The transport above the timeline: first / back / play / forward / last, loop, speed, and the
frame and time readout (type a frame to jump there).

Playback moves `Document.frame` by the wall clock, so it keeps real time when a redraw is slow;
moving the frame is not an edit (no command).
"""

from __future__ import annotations

import time

from PySide6.QtCore import QSignalBlocker, Qt, QTimer, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QHBoxLayout,
    QLabel,
    QSizePolicy,
    QSpinBox,
    QStyle,
    QToolButton,
    QWidget,
)

from defmove_gui.document import Document

SPEEDS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0)


class Transport(QWidget):
    """Playback controls and readout of `doc`'s current frame. `playingChanged(bool)`."""

    playingChanged = Signal(bool)  # noqa: N815 - Qt signal name

    def __init__(self, doc: Document, parent: QWidget | None = None):
        super().__init__(parent)
        self.doc = doc
        self.speed = 1.0
        self._build()
        self._timer = QTimer(self)
        self._timer.setTimerType(Qt.TimerType.PreciseTimer)
        self._timer.timeout.connect(self._tick)
        self._play_origin = (0.0, 0)
        doc.subscribe(self._on_doc)
        self.refresh_range()
        self.refresh_frame()

    def _build(self) -> None:
        bar = QHBoxLayout(self)
        bar.setContentsMargins(0, 0, 0, 0)
        bar.setSpacing(3)

        icons = QStyle.StandardPixmap

        def button(icon: QStyle.StandardPixmap, tip: str, slot) -> QToolButton:
            b = QToolButton(self)
            b.setIcon(self.style().standardIcon(icon))
            b.setToolTip(tip)
            b.setAutoRaise(True)
            b.clicked.connect(slot)
            bar.addWidget(b)
            return b

        self.first_button = button(
            icons.SP_MediaSkipBackward, "Go to the first frame (Home)", self.go_first
        )
        self.back_button = button(
            icons.SP_MediaSeekBackward,
            "Step back one frame (←; Shift+← for ten)",
            lambda: self.step(-1),
        )
        self.play_button = button(icons.SP_MediaPlay, "Play or pause (Space)", self.toggle_play)
        self.play_button.setCheckable(True)
        self.forward_button = button(
            icons.SP_MediaSeekForward,
            "Step forward one frame (→; Shift+→ for ten)",
            lambda: self.step(1),
        )
        self.last_button = button(
            icons.SP_MediaSkipForward, "Go to the last frame (End)", self.go_last
        )
        self.loop_box = QCheckBox("loop", self)
        self.loop_box.setChecked(True)
        self.loop_box.setToolTip("Play the clip round and round instead of stopping at the end")
        bar.addWidget(self.loop_box)
        self.speed_box = QComboBox(self)
        for s in SPEEDS:
            self.speed_box.addItem(f"{s:g}×", s)
        self.speed_box.setCurrentIndex(SPEEDS.index(1.0))
        self.speed_box.setToolTip("Playback speed: slow it down to study a fast move")
        self.speed_box.currentIndexChanged.connect(self._speed_changed)
        bar.addWidget(self.speed_box)
        bar.addSpacing(12)
        bar.addWidget(QLabel("frame", self))
        self.frame_box = QSpinBox(self)
        self.frame_box.setToolTip("The current frame; type a number to jump there")
        self.frame_box.setKeyboardTracking(False)
        self.frame_box.valueChanged.connect(self.doc.set_frame)
        bar.addWidget(self.frame_box)
        self.count_label = QLabel("/ 0", self)
        bar.addWidget(self.count_label)
        self.time_label = QLabel("0.000 s", self)
        self.time_label.setToolTip("Time of the current frame from the start of the clip")
        self.time_label.setMinimumWidth(70)
        self.time_label.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        bar.addSpacing(8)
        bar.addWidget(self.time_label)
        bar.addStretch(1)
        bar.addSpacing(16)
        hint = QLabel(
            "drag a bar to shift it · its handles to retime · double-click to select", self
        )
        hint.setStyleSheet("color: #8a8f98;")
        hint.setToolTip(hint.text())
        # The hint may shrink away: it must not set the timeline's (and so the docks') width.
        hint.setMinimumWidth(0)
        hint.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        bar.addWidget(hint, 1)

    # ------------------------------------------------------------------ model -> view
    def _on_doc(self, event: str) -> None:
        if event == "clip":
            self.stop()
            self.refresh_range()
            self.refresh_frame()
        elif event == "frame":
            self.refresh_frame()

    def refresh_range(self) -> None:
        last = max(self.doc.n_frames - 1, 0)
        with QSignalBlocker(self.frame_box):
            self.frame_box.setRange(0, last)
        self.count_label.setText(f"/ {last}")

    def refresh_frame(self) -> None:
        with QSignalBlocker(self.frame_box):
            self.frame_box.setValue(self.doc.frame)
        self.time_label.setText(f"{self.doc.time:.3f} s")

    # ------------------------------------------------------------------ playback
    @property
    def playing(self) -> bool:
        return self._timer.isActive()

    def toggle_play(self) -> None:
        if self.playing:
            self.stop()
        else:
            self.play()

    def play(self) -> None:
        if not self.doc.has_clip or self.doc.n_frames < 2:
            return
        if self.doc.frame >= self.doc.n_frames - 1 and not self.loop_box.isChecked():
            self.doc.set_frame(0)
        self._play_origin = (time.monotonic(), self.doc.frame)
        self._timer.start(max(1, int(1000 * self.doc.frame_time / self.speed / 2)))
        self._set_play_button(True)

    def stop(self) -> None:
        self._timer.stop()
        self._set_play_button(False)

    def _set_play_button(self, playing: bool) -> None:
        with QSignalBlocker(self.play_button):
            self.play_button.setChecked(playing)
        pixmaps = QStyle.StandardPixmap
        icon = pixmaps.SP_MediaPause if playing else pixmaps.SP_MediaPlay
        self.play_button.setIcon(self.style().standardIcon(icon))
        self.playingChanged.emit(playing)

    def _tick(self) -> None:
        # Frames follow the wall clock, so playback keeps real time even when a redraw is slow.
        t0, f0 = self._play_origin
        n = self.doc.n_frames
        f = f0 + int((time.monotonic() - t0) * self.speed / self.doc.frame_time)
        if f >= n:
            if self.loop_box.isChecked():
                f %= n
            else:
                f = n - 1
                self.stop()
        self.doc.set_frame(f)

    def _speed_changed(self, index: int) -> None:
        self.speed = float(self.speed_box.itemData(index))
        if self.playing:
            self.play()

    def step(self, delta: int) -> None:
        self.stop()
        self.doc.set_frame(self.doc.frame + delta)

    def go_first(self) -> None:
        self.stop()
        self.doc.set_frame(0)

    def go_last(self) -> None:
        self.stop()
        self.doc.set_frame(self.doc.n_frames - 1)
