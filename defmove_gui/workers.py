"""Solving off the UI thread: a live preview of the current frame, then the real re-solve.

`SolveController` watches the document. After every change of the clip or the set it cancels
the running job and, once the solver is ready:

- previews the current frame on the preview thread (`PreparedEdit.solve_frame`, warm-started
  from the pose the document shows now), so the view answers within a frame or two. During a
  goal drag that is all it does: one request slot, so when moves come faster than solves only
  the newest target is solved (never a queue), and the real re-solve waits for the release;
- re-solves the document's pending frames for real on a job thread: one `PreparedEdit.solve`
  call per run of consecutive pending frames (the solver re-solves a frame's run from its
  start, so fewer, larger calls cost less), the run at the cursor first, each handed to the
  document as soon as it is solved. `solve` is what `edit_clip`, and so `defmove apply`,
  computes: once idle, the document holds exactly that.

A preview is shown with `Document.show_preview`: the frame stays pending, so the real solve
always replaces it. A job carries the document revision it was started for, and
`Document.apply_solution` refuses a result from any other revision, so a result that finishes
after the next edit never reaches the view. The problem is prepared once per document revision
(`PreparedCache`), shared by both threads.

At start the solver's compiled kernels are warmed (compiled, or loaded from their disk cache)
on a thread of their own; until then nothing is solved (`is_ready` is False, the status bar
says so) and edits made meanwhile are solved once it is ready.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from defmove_gui.document import Document
from solver.clip import Clip
from solver.errors import SolveCancelledError
from solver.ik.edit import PreparedEdit, prepare_edit
from solver.sets.model import BoundSet

log = logging.getLogger(__name__)

PROGRESS_INTERVAL = 0.25  # s between progress reports within a solve call: each redraws the window
# The background re-solve runs below the UI's priority (Linux nice values are per thread and
# the solver's pool threads inherit it): on a machine with few cores its threads would otherwise
# take the cores the window needs to draw (software OpenGL renders on the CPU too), and the
# event loop would be late by a redraw or more. The drag preview keeps the normal priority.
BACKGROUND_NICE = 10


def lower_this_threads_priority(nice: int = BACKGROUND_NICE) -> bool:
    """Raise the calling thread's nice value by `nice` (Linux only: there a thread has its own
    nice value, and the threads it starts inherit it); True if it was lowered."""
    if not sys.platform.startswith("linux"):
        return False
    tid = threading.get_native_id()
    try:
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice))
    except OSError:
        return False
    return True


def warm_up_kernels() -> None:
    """Compile the solver's kernels, or load them from their disk cache; returns when ready.
    A first compile runs in a child process: Numba holds the GIL while it compiles (about a minute),
    which would freeze the window."""
    from solver.ik.kernels import warm_up

    warm_up(in_subprocess=True)


def solve_calls(pending: np.ndarray, current: int, most: int | None = None) -> list[np.ndarray]:
    """The sorted pending frames (N,) as solve calls: one per run of consecutive frames (cut
    into pieces of at most `most` frames when given), the run at or after `current` first,
    then onwards, wrapping round (the frames near the cursor settle first)."""
    if pending.size == 0:
        return []
    runs = np.split(pending, np.flatnonzero(np.diff(pending) > 1) + 1)
    first = next((i for i, r in enumerate(runs) if r[-1] >= current), 0)
    ordered = runs[first:] + runs[:first]
    if most is None:
        return ordered
    return [r[i : i + most] for r in ordered for i in range(0, r.size, most)]


class PreparedCache:
    """The newest document revision's `PreparedEdit`, built once by whichever thread asks first."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._revision = -1
        self._prep: PreparedEdit | None = None
        self.built = 0  # preparations made (for tests and benchmarks)

    def get(self, revision: int, clip: Clip, bound: BoundSet) -> PreparedEdit:
        with self._lock:
            if self._prep is not None and self._revision == revision:
                return self._prep
            prep = prepare_edit(clip, bound, reuse=self._prep)  # a drag: retargeted
            self.built += 1
            if revision > self._revision:  # a late request never evicts a newer revision
                self._revision, self._prep = revision, prep
            return prep


@dataclass(frozen=True, eq=False)
class PreviewRequest:
    """Solve `frame` alone for document `revision`, starting from `start` (C,) channels.
    `drag` numbers the goal drag it belongs to (0: none)."""

    revision: int
    clip: Clip
    bound: BoundSet
    frame: int
    start: np.ndarray
    drag: int


@dataclass(frozen=True, eq=False)
class PreviewResult:
    """A solved preview: `channels` (C,), `errors` (K,); the seconds its preparation (0 when
    the revision's PreparedEdit was already built) and its solve took."""

    request: PreviewRequest
    channels: np.ndarray
    errors: np.ndarray
    prepare_seconds: float
    solve_seconds: float


class NewestOnlyThread:
    """One thread running `work` on the newest request: a request made while another one is
    being worked on replaces any request still waiting (one slot, never a queue), so the
    thread never falls behind the mouse."""

    def __init__(self, work: Callable[[object], None], name: str):
        self._work = work
        self._wake = threading.Condition()
        self._waiting: object | None = None
        self._stopped = False
        self.replaced = 0  # requests dropped for a newer one before they were worked on
        self.thread = threading.Thread(target=self._loop, daemon=True, name=name)
        self.thread.start()

    def request(self, req: object) -> None:
        with self._wake:
            if self._waiting is not None:
                self.replaced += 1
            self._waiting = req
            self._wake.notify()

    def _loop(self) -> None:
        while True:
            with self._wake:
                while self._waiting is None and not self._stopped:
                    self._wake.wait()
                if self._stopped:
                    return
                req, self._waiting = self._waiting, None
            self._work(req)

    def stop(self, timeout: float) -> None:
        with self._wake:
            self._stopped = True
            self._waiting = None
            self._wake.notify()
        self.thread.join(timeout)


@dataclass
class SolveJob:
    """One background re-solve for document `revision`: `calls` frame arrays, in order."""

    revision: int
    clip: Clip
    bound: BoundSet
    calls: list[np.ndarray]
    cancel: threading.Event = field(default_factory=threading.Event)
    thread: threading.Thread | None = None

    @property
    def total(self) -> int:
        return sum(int(c.size) for c in self.calls)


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
    nothing is pending any more, `failed(message)` when the solver raised something
    unexpected, `gave_up(message)` when that was the running re-solve (its frames stay pending
    until the next change; no `idle` comes), `ready()` once the kernels are warm,
    `previewing(frame)` when a goal drag starts (the frame shown live; the rest waits for the
    release).

    `chunk_frames` caps the frames of one solve call (None: a whole run of pending frames);
    `warm_up` replaces `warm_up_kernels` (tests inject a slow one).
    """

    progress = Signal(int, int, int, int)
    idle = Signal()
    failed = Signal(str)
    gave_up = Signal(str)
    ready = Signal()
    previewing = Signal(int)
    _chunk_ready = Signal(object)
    _job_progress = Signal(int, int)
    _job_failed = Signal(int, str)
    _preview_ready = Signal(object)
    _warmed = Signal(float, str)

    def __init__(
        self,
        doc: Document,
        chunk_frames: int | None = None,
        parent: QObject | None = None,
        warm_up: Callable[[], None] | None = None,
    ):
        super().__init__(parent)
        self.doc = doc
        self.chunk_frames = chunk_frames
        self.job: SolveJob | None = None
        self.jobs_started = 0
        self.jobs_cancelled = 0
        self.chunks_refused = 0
        self.previews_shown = 0
        self.previews_refused = 0
        self.last_preview: PreviewResult | None = None  # the newest preview drawn
        self.is_ready = False
        self.warm_up_seconds: float | None = None
        self.cache = PreparedCache()
        self._drag = 0  # number of the goal drag in progress (0: none)
        self._drags = 0
        self._threads: list[threading.Thread] = []
        self._restart = QTimer(self)
        self._restart.setSingleShot(True)
        self._restart.setInterval(0)
        self._restart.timeout.connect(self.restart)
        self._chunk_ready.connect(self._on_chunk)
        self._job_progress.connect(self._on_job_progress)
        self._job_failed.connect(self._on_failed)
        self._preview_ready.connect(self._on_preview)
        self._warmed.connect(self._on_warmed)
        self.previews = NewestOnlyThread(self._solve_preview, "solve-preview")
        doc.subscribe(self._on_doc)
        threading.Thread(
            target=self._warm, args=(warm_up or warm_up_kernels,), daemon=True, name="warm-up"
        ).start()

    # ------------------------------------------------------------------ scheduling
    def _on_doc(self, event: str) -> None:
        if event in ("clip", "set"):
            self.cancel()
            if self._drag:
                self._preview_current()
            else:
                # Several changes in one event-loop pass start one job.
                self._restart.start()

    @property
    def busy(self) -> bool:
        return self.job is not None or self._restart.isActive()

    @property
    def dragging(self) -> bool:
        return self._drag != 0

    def begin_drag(self) -> None:
        """A goal drag starts: each change now previews the current frame only; the real
        re-solve waits for `end_drag`."""
        self.cancel()
        self._restart.stop()
        self._drags += 1
        self._drag = self._drags
        if self.is_ready:  # else the status keeps saying the solver is being prepared
            self.previewing.emit(self.doc.frame)

    def end_drag(self) -> None:
        """The drag is over (released or cancelled): re-solve the pending frames for real."""
        if self._drag:
            self._drag = 0
            self._restart.start()

    def cancel(self) -> None:
        if self.job is not None:
            self.job.cancel.set()
            self.jobs_cancelled += 1
            self.job = None

    def restart(self) -> None:
        """Preview the current frame and re-solve the document's pending frames (cancelling a
        running job); nothing before the solver is ready."""
        self.cancel()
        doc = self.doc
        if doc.clip is None or doc.bound is None or not self.is_ready:
            return
        pending = np.flatnonzero(doc.pending)
        if pending.size == 0:
            self.idle.emit()
            return
        self._preview_current()
        calls = solve_calls(pending, doc.frame, self.chunk_frames)
        job = SolveJob(doc.revision, doc.clip, doc.bound, calls)
        job.thread = threading.Thread(
            target=self._run, args=(job,), daemon=True, name=f"solve-{job.revision}"
        )
        self.job = job
        self.jobs_started += 1
        self._threads = [t for t in self._threads if t.is_alive()]
        self._threads.append(job.thread)
        job.thread.start()
        self.progress.emit(0, job.total, *self._span(job))

    def _preview_current(self) -> None:
        """Ask the preview thread for the current frame, if it is out of date."""
        doc = self.doc
        f = doc.frame
        if not self.is_ready or doc.clip is None or doc.bound is None or not doc.pending[f]:
            return
        start = np.array(doc.edited_channels[f])
        self.previews.request(
            PreviewRequest(doc.revision, doc.clip, doc.bound, f, start, self._drag)
        )

    # ------------------------------------------------------------------ worker threads
    def _warm(self, warm_up: Callable[[], None]) -> None:
        t = time.perf_counter()
        message = ""
        try:
            warm_up()
        except Exception as exc:  # solving may still work, compiling on first use
            log.exception("solver warm-up failed")
            message = f"{type(exc).__name__}: {exc}"
        with contextlib.suppress(RuntimeError):  # the window closed while the kernels compiled
            self._warmed.emit(time.perf_counter() - t, message)

    def _solve_preview(self, req: PreviewRequest) -> None:
        try:
            t0 = time.perf_counter()
            prep = self.cache.get(req.revision, req.clip, req.bound)
            t1 = time.perf_counter()
            channels, errors = prep.solve_frame(req.frame, start=req.start)
            t2 = time.perf_counter()
        except Exception:
            # Not told to the animator: the real solve of the same frame follows and tells.
            log.exception("preview solve failed")
            return
        result = PreviewResult(req, np.array(channels), np.array(errors), t1 - t0, t2 - t1)
        with contextlib.suppress(RuntimeError):  # the window closed meanwhile
            self._preview_ready.emit(result)

    def _run(self, job: SolveJob) -> None:
        lower_this_threads_priority()
        done = 0
        total = job.total
        try:
            prep = self.cache.get(job.revision, job.clip, job.bound)
            for frames in job.calls:
                if job.cancel.is_set():
                    return
                result = prep.solve(
                    frames=frames,
                    cancel=job.cancel.is_set,
                    progress=self._progress_reporter(job, done, int(frames.size)),
                )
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

    def _progress_reporter(
        self, job: SolveJob, before: int, size: int
    ) -> Callable[[int, int], None]:
        """`progress(done, total)` for one solve call of `size` frames after `before` frames,
        reported to the UI thread at most every PROGRESS_INTERVAL."""
        last = [time.perf_counter()]

        def report(done: int, total: int) -> None:
            now = time.perf_counter()
            if total and now - last[0] >= PROGRESS_INTERVAL:
                last[0] = now
                self._job_progress.emit(job.revision, before + size * done // total)

        return report

    # ------------------------------------------------------------------ UI thread
    def _on_warmed(self, seconds: float, message: str) -> None:
        self.is_ready = True
        self.warm_up_seconds = seconds
        if message:
            self.failed.emit(f"Preparing the solver failed ({message}); it compiles on first use.")
        self.ready.emit()
        if self._drag:
            self._preview_current()
        elif self.doc.clip is not None:
            self.restart()

    def _on_preview(self, result: PreviewResult) -> None:
        req, doc = result.request, self.doc
        # During a drag a preview of an older target is still the nearest picture there is
        # (the newest is on its way); otherwise only one of the current revision is shown.
        fresh = req.revision == doc.revision or (req.drag != 0 and req.drag == self._drag)
        previous, self.last_preview = self.last_preview, result  # as the listeners see it
        if fresh and req.clip is doc.clip and doc.show_preview(req.frame, result.channels):
            self.previews_shown += 1
        else:
            self.last_preview = previous
            self.previews_refused += 1

    def _on_job_progress(self, revision: int, done: int) -> None:
        job = self.job
        if job is not None and job.revision == revision:
            self.progress.emit(done, job.total, *self._span(job))

    @staticmethod
    def _span(job: SolveJob) -> tuple[int, int]:
        return min(int(c[0]) for c in job.calls), max(int(c[-1]) for c in job.calls)

    def _on_chunk(self, chunk: ChunkResult) -> None:
        if not self.doc.apply_solution(chunk.revision, chunk.frames, chunk.channels, chunk.errors):
            self.chunks_refused += 1
            return
        job = self.job
        if job is None or job.revision != chunk.revision:
            return
        self.progress.emit(chunk.done, chunk.total, *self._span(job))
        if chunk.done >= chunk.total:
            self.job = None
            if self.doc.pending.any():
                # Frames that became pending while this job ran (none normally: edits restart).
                self._restart.start()
            else:
                self.idle.emit()

    def _on_failed(self, revision: int, message: str) -> None:
        running = self.job is not None and self.job.revision == revision
        if running:
            self.job = None
        self.failed.emit(message)
        if running:  # (a cancelled job's failure: the job that replaced it goes on)
            self.gave_up.emit(message)

    def shutdown(self, timeout: float = 5.0) -> None:
        """Cancel and wait (bounded) for the solving threads: at exit only, never while editing.
        (A warm-up still compiling is left to finish on its own: it changes nothing.)"""
        self._restart.stop()
        self.cancel()
        deadline = time.monotonic() + timeout
        self.previews.stop(timeout)
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))
        self._threads.clear()
