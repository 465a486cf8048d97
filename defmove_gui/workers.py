"""Re-solving in the background: the current frame first, then the rest of the pending frames.

`SolveController` watches the document. After every change of the clip or the set it cancels the
running job and starts a new one for the document's `pending` frames, the current frame first (so
the view answers within a frame or two), then the others in chunks, each chunk handed to the
document as soon as it is solved. The solving itself is `solver.ik.edit.edit_clip`, the very
function `defmove apply` uses, run on a Python thread; the UI thread never waits on it.

A job carries the document revision it was started for; `Document.apply_solution` refuses a
chunk from any other revision, so a result that finishes after the next edit never reaches the
view.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from defmove_gui.document import Document
from solver.clip import Clip
from solver.errors import SolveCancelledError
from solver.ik.edit import edit_clip
from solver.sets.model import BoundSet

log = logging.getLogger(__name__)


@dataclass
class SolveJob:
    """One background solve: `frames` in solving order, for document `revision`."""

    revision: int
    clip: Clip
    bound: BoundSet
    frames: np.ndarray
    chunk: int
    cancel: threading.Event = field(default_factory=threading.Event)
    thread: threading.Thread | None = None

    def chunks(self) -> list[np.ndarray]:
        """The current frame alone first, then the rest in slices of `chunk` frames."""
        if self.frames.size == 0:
            return []
        head, rest = self.frames[:1], self.frames[1:]
        return [head] + [rest[i : i + self.chunk] for i in range(0, rest.size, self.chunk)]


@dataclass(frozen=True)
class ChunkResult:
    revision: int
    frames: np.ndarray
    channels: np.ndarray
    errors: np.ndarray
    done: int
    total: int


class SolveController(QObject):
    """Keeps the document's solution up to date; see the module docstring.

    Signals: `progress(done, total, first_frame, last_frame)` while a job runs, `idle()` when
    nothing is pending any more, `failed(message)` when the solver raised something unexpected.
    """

    progress = Signal(int, int, int, int)
    idle = Signal()
    failed = Signal(str)
    _chunk_ready = Signal(object)
    _job_failed = Signal(int, str)

    def __init__(self, doc: Document, chunk_frames: int = 96, parent: QObject | None = None):
        super().__init__(parent)
        self.doc = doc
        self.chunk_frames = chunk_frames
        self.job: SolveJob | None = None
        self.jobs_started = 0
        self.jobs_cancelled = 0
        self.chunks_refused = 0
        self._threads: list[threading.Thread] = []
        self._restart = QTimer(self)
        self._restart.setSingleShot(True)
        self._restart.setInterval(0)
        self._restart.timeout.connect(self.restart)
        self._chunk_ready.connect(self._on_chunk)
        self._job_failed.connect(self._on_failed)
        doc.subscribe(self._on_doc)

    # ------------------------------------------------------------------ scheduling
    def _on_doc(self, event: str) -> None:
        if event in ("clip", "set"):
            # Several changes in one event-loop pass start one job.
            self.cancel()
            self._restart.start()

    @property
    def busy(self) -> bool:
        return self.job is not None or self._restart.isActive()

    def cancel(self) -> None:
        if self.job is not None:
            self.job.cancel.set()
            self.jobs_cancelled += 1
            self.job = None

    def restart(self) -> None:
        """Start solving the document's pending frames (cancelling a running job)."""
        self.cancel()
        doc = self.doc
        if doc.clip is None or doc.bound is None:
            return
        pending = np.flatnonzero(doc.pending)
        if pending.size == 0:
            self.idle.emit()
            return
        cur = doc.frame
        # The current frame first, then onwards from it and wrapping round: the animator sees
        # the frames near the cursor settle first.
        order = np.concatenate([pending[pending >= cur], pending[pending < cur]])
        job = SolveJob(doc.revision, doc.clip, doc.bound, order, self.chunk_frames)
        job.thread = threading.Thread(
            target=self._run, args=(job,), daemon=True, name=f"solve-{job.revision}"
        )
        self.job = job
        self.jobs_started += 1
        self._threads = [t for t in self._threads if t.is_alive()]
        self._threads.append(job.thread)
        job.thread.start()
        self.progress.emit(0, int(order.size), int(pending[0]), int(pending[-1]))

    # ------------------------------------------------------------------ worker thread
    def _run(self, job: SolveJob) -> None:
        done = 0
        total = int(job.frames.size)
        try:
            for frames in job.chunks():
                if job.cancel.is_set():
                    return
                frames = np.sort(frames)
                result = edit_clip(job.clip, job.bound, frames=frames, cancel=job.cancel.is_set)
                done += int(frames.size)
                self._chunk_ready.emit(
                    ChunkResult(
                        job.revision,
                        frames,
                        np.array(result.clip.channels[frames]),
                        np.array(result.errors[frames]),
                        done,
                        total,
                    )
                )
        except SolveCancelledError:
            return
        except Exception as exc:
            log.exception("solver failed")
            self._job_failed.emit(job.revision, f"{type(exc).__name__}: {exc}")

    # ------------------------------------------------------------------ UI thread
    def _on_chunk(self, chunk: ChunkResult) -> None:
        if not self.doc.apply_solution(chunk.revision, chunk.frames, chunk.channels, chunk.errors):
            self.chunks_refused += 1
            return
        job = self.job
        if job is None or job.revision != chunk.revision:
            return
        first, last = int(job.frames.min()), int(job.frames.max())
        self.progress.emit(chunk.done, chunk.total, first, last)
        if chunk.done >= chunk.total:
            self.job = None
            if self.doc.pending.any():
                # Frames that became pending while this job ran (none normally: edits restart).
                self._restart.start()
            else:
                self.idle.emit()

    def _on_failed(self, revision: int, message: str) -> None:
        if self.job is not None and self.job.revision == revision:
            self.job = None
        self.failed.emit(message)

    def shutdown(self, timeout: float = 5.0) -> None:
        """Cancel and wait (bounded) for the worker threads: at exit only, never while editing."""
        self._restart.stop()
        self.cancel()
        deadline = time.monotonic() + timeout
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))
        self._threads.clear()
