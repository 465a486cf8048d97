"""The editor's drag benchmark: a mouse move on the demo's elbow goal -> the new pose drawn, and
the UI thread's event-loop latency while a whole clip re-solves. Drives the real window:

    xvfb-run -a -s "-screen 0 1280x1024x24" env QT_QPA_PLATFORM=xcb \\
        .venv/bin/python benchmarks/bench_drag.py [--moves N] [--solves N] [--no-long]

MainWindow (1280x800) opens the demo dance with its set, on frame 270 (the elbow goal fully
on); the left-elbow goal marker is dragged with real mouse events (a QMouseEvent per move sent
to the 3D view, as Qt delivers the window system's) round a circle of 40 px. What is timed:

- warm-up: window created -> the solver's `ready` (its kernels compiled or loaded);
- move -> drawn, paced: from sending one move to the end of the first paint of the 3D view
  (its `frameSwapped` signal: the frame composed and swapped) that shows the pose previewed
  for that move's goal position; the next move is sent once it is drawn;
- move -> drawn, 60 Hz: moves sent every 16.7 ms by a timer whatever the solver does, as a
  hand moves; a move's time runs to the first drawn pose solved for it or for a later move
  (the solver coalesces: a move overtaken before it is solved counts the newer move's pose);
- for each move also: move -> the preview in the document (solved on the preview thread and
  handed over) and move -> the view's paintGL done with that pose; and the preview thread's own
  prepare_edit and solve_frame times. "A frame with nothing new" is the cost of one frame of
  the window on this display (update -> swapped): the floor under the on-screen figures;
- release -> solved: from the release to the real re-solve of the goal's range in the document;
- event-loop latency while a whole clip re-solves: a 5 ms QTimer records each tick's lateness
  (interval - 5 ms) from an edit that makes every active frame pending (toggling joint-angle
  preservation) until the solver is idle. On the demo (180 active frames) and, unless
  --no-long, on CMU jump (2752 frames) with bench_solver's reference set, every frame active.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_solver import DEFAULT_CLIPS, reference_set
from PySide6.QtCore import QCoreApplication, QEvent, Qt, QTimer
from PySide6.QtWidgets import QApplication

from defmove_gui import scene
from defmove_gui.drag_capture import send_mouse, wait_until
from defmove_gui.main_window import MainWindow
from defmove_gui.settings import Settings
from defmove_resources import resource_path
from solver.files.bvh import read_bvh
from solver.sets.io import constraint_set_from_dict

ELBOW = 2  # the demo set's constraints: the two feet, the left elbow, the left wrist
DRAG_FRAME = 270  # 2.25 s: inside the elbow goal's hold (2.0-2.5 s)
RADIUS_PX = 40.0
START_PX = 8.0  # an untimed first move, past Qt's drag threshold
TICK_MS = 5


class DrawLog:
    """When each goal position reached the document, its preview, the view's paint, the screen.

    Every list holds (time, revision), a revision being one goal position: `applied` each set
    update (a move reached the document); `previewed` each preview handed to the document (the
    revision it was solved for); `painted` each end of the view's paintGL and `drawn` each
    frame swapped (composed on screen), with the revision of the preview its pose came from."""

    def __init__(self, w: MainWindow):
        self.w = w
        self.shown = -1  # revision of the preview in the document's current frame
        self.posed = -1  # revision of the pose handed to the view
        self.applied: list[tuple[float, int]] = []
        self.previewed: list[tuple[float, int]] = []
        self.painted: list[tuple[float, int]] = []
        self.drawn: list[tuple[float, int]] = []
        self.paint_begun: list[tuple[float, int]] = []
        self.preview_ms: list[tuple[float, float]] = []  # (prepare, solve_frame) per preview
        w.doc.subscribe(self._on_doc)
        view = w.view
        real_set_pose, real_paint = view.set_pose, view.paintGL

        def set_pose(p_world, end_sites=None):
            self.posed = self.shown
            real_set_pose(p_world, end_sites)

        def paint_gl():
            posed = self.posed
            self.paint_begun.append((time.perf_counter(), posed))
            real_paint()
            self.painted.append((time.perf_counter(), posed))

        view.set_pose, view.paintGL = set_pose, paint_gl
        real_show_preview = w.doc.show_preview

        def show_preview(frame, channels):
            # the preview's revision known before any listener draws it (the view may)
            shown = self.shown
            preview = self.w.solver.last_preview
            self.shown = preview.request.revision
            # handed to the document (its listeners, which may draw it, come after)
            self.previewed.append((time.perf_counter(), self.shown))
            self.preview_ms.append((1e3 * preview.prepare_seconds, 1e3 * preview.solve_seconds))
            if not real_show_preview(frame, channels):
                self.shown = shown
                self.previewed.pop()
                self.preview_ms.pop()
                return False
            return True

        w.doc.show_preview = show_preview
        view.frameSwapped.connect(lambda: self.drawn.append((time.perf_counter(), self.posed)))
        self.stages = Stages(w, self)

    def _on_doc(self, event: str) -> None:
        now = time.perf_counter()
        if event == "set":
            self.applied.append((now, self.w.doc.revision))

    @staticmethod
    def first(events: list[tuple[float, int]], revision: int, after: float) -> float | None:
        """The first event at or after `after` for `revision` or a later one."""
        return next((t for t, r in events if r >= revision and t >= after), None)

    def first_drawn(self, revision: int, after: float) -> float | None:
        return self.first(self.drawn, revision, after)

    def revision_of_move(self, sent: float) -> int | None:
        return next((r for t, r in self.applied if t >= sent), None)

    def timings(self, sent: list[float]) -> dict[str, list[float]]:
        """For moves sent at `sent`: ms from each to its preview, paint and frame on screen."""
        out: dict[str, list[float]] = {"previewed": [], "painted": [], "drawn": []}
        for t0 in sent:
            rev = self.revision_of_move(t0)
            if rev is None:
                continue
            for name in out:
                t = self.first(getattr(self, name), rev, t0)
                if t is not None:
                    out[name].append(1e3 * (t - t0))
        return out


class Stages:
    """Timestamps of the steps between a move and its frame on screen (the breakdown):
    the move event handled by the view (in, out), the preview asked of the preview thread
    (queued), its solve on that thread (start, end), the preview taken in by the document on
    the UI thread (in, out: every listener run), the pose handed to the view's GL items (the
    view link's refresh: first and last setter), the view's paint begun and ended, the frame
    swapped. Each is a list of perf_counter times."""

    NAMES = (
        "move_in", "move_out", "queued", "solve_start", "solve_end", "preview_in",
        "preview_out", "refresh_start", "refresh_end",
    )  # fmt: skip

    def __init__(self, w: MainWindow, log: DrawLog):
        self.t: dict[str, list[float]] = {n: [] for n in self.NAMES}
        self.log = log
        view, solver, doc = w.view, w.solver, w.doc

        def stamp(name: str, real):
            def wrapped(*args, **kwargs):
                self.t[name + "_in" if name in ("move", "preview") else name + "_start"].append(
                    time.perf_counter()
                )
                try:
                    return real(*args, **kwargs)
                finally:
                    self.t[name + "_out" if name in ("move", "preview") else name + "_end"].append(
                        time.perf_counter()
                    )

            return wrapped

        view.mouseMoveEvent = stamp("move", view.mouseMoveEvent)
        doc.show_preview = stamp("preview", doc.show_preview)
        solver.previews._work = stamp("solve", self._cpu_timed(solver.previews._work))
        real_request, real_set_planted = solver.previews.request, view.set_planted

        def request(req):
            self.t["queued"].append(time.perf_counter())
            real_request(req)

        def set_planted(*args, **kwargs):
            real_set_planted(*args, **kwargs)
            self.t["refresh_end"].append(time.perf_counter())

        solver.previews.request, view.set_planted = request, set_planted
        real_set_pose = view.set_pose  # DrawLog's wrapper, set before this

        def set_pose(*args, **kwargs):
            self.t["refresh_start"].append(time.perf_counter())
            real_set_pose(*args, **kwargs)

        view.set_pose = set_pose
        # each document listener's time per event, during the paced drag (`listener_ms`)
        self.listener_ms: dict[tuple[str, str], list[float]] = {}
        self.timing_listeners = False
        doc._listeners[:] = [self._timed(cb) for cb in doc._listeners]

    def _cpu_timed(self, work):
        """`work` recording the CPU time its thread spent in it (`solve_cpu_ms`)."""
        self.solve_cpu_ms: list[float] = []

        def timed(req) -> None:
            t = time.thread_time()
            work(req)
            self.solve_cpu_ms.append(1e3 * (time.thread_time() - t))

        return timed

    def _timed(self, callback):
        owner = getattr(callback, "__self__", None)
        name = type(owner).__name__ if owner is not None else callback.__qualname__

        def timed(event: str) -> None:
            if not self.timing_listeners:
                callback(event)
                return
            t = time.perf_counter()
            callback(event)
            self.listener_ms.setdefault((event, name), []).append(1e3 * (time.perf_counter() - t))

        return timed

    def first(self, name: str, after: float, before: float) -> float | None:
        return next((t for t in self.t[name] if after <= t < before), None)

    def breakdown(self, sent: list[float]) -> dict[str, list[float]]:
        """Per paced move (each drawn before the next is sent): ms of each step, from the
        previous step's end. The paint is the first whose pose is the move's revision."""
        steps = {
            "move sent -> view's mouseMoveEvent": [],
            "mouseMoveEvent -> preview queued": [],
            "preview queued -> mouseMoveEvent returns": [],
            "preview queued -> solve starts (thread)": [],
            "solve (prepare + solve_frame, thread)": [],
            "solve done -> document takes it (UI)": [],
            "preview taken -> pose refresh begins": [],
            "pose refresh (GL items set)": [],
            "refresh done -> paintGL begins": [],
            "paintGL": [],
            "paintGL done -> swapped": [],
            "total: move sent -> swapped": [],
            "paints per move (the last with its pose)": [],
        }
        log = self.log
        ends = [*sent[1:], float("inf")]
        for t0, t1 in zip(sent, ends, strict=True):
            rev = log.revision_of_move(t0)
            if rev is None:
                continue
            f = {n: self.first(n, t0, t1) for n in self.NAMES}
            sw = log.first(log.drawn, rev, t0)
            pe = log.first(log.painted, rev, t0)
            pb = next(
                (t for t, r in reversed(log.paint_begun) if r >= rev and t <= (pe or 0)), None
            )
            # the preview of this move: the last one before its paint
            pin = max((t for t in self.t["preview_in"] if t0 <= t < (pb or t1)), default=None)
            sst = max((t for t in self.t["solve_start"] if t0 <= t < (pin or t1)), default=None)
            sen = next((t for t in self.t["solve_end"] if sst is not None and t >= sst), None)
            # the refresh: in the preview's listeners (the view link's drag path) or after them
            rs = next((t for t in self.t["refresh_start"] if pin is not None and t >= pin), None)
            re = next((t for t in self.t["refresh_end"] if rs is not None and t >= rs), None)
            if None in (f["move_in"], f["queued"], f["move_out"], sst, sen, pin, rs, re, pb, pe,
                        sw):  # fmt: skip
                continue
            vals = [
                f["move_in"] - t0, f["queued"] - f["move_in"], f["move_out"] - f["queued"],
                sst - f["queued"], sen - sst, pin - sen, rs - pin, re - rs,
                pb - re, pe - pb, sw - pe, sw - t0,
            ]  # fmt: skip
            vals = [1e3 * v for v in vals]
            vals.append(sum(1 for t, _r in log.paint_begun if t0 <= t <= pb))
            for k, v in zip(steps, vals, strict=True):
                steps[k].append(v)
        return steps


def open_window(app: QApplication, clip, cset) -> tuple[MainWindow, float]:
    t = time.perf_counter()
    # A fresh settings file: a layout saved by an earlier run would change the view's size.
    w = MainWindow(Settings(str(Path(tempfile.mkdtemp(prefix="defmove-bench-drag-")) / "s.ini")))
    w.resize(1280, 800)
    w.show()
    wait_until(app, lambda: w.view.isVisible() and w.solver.is_ready, timeout=600)
    warm = time.perf_counter() - t
    if isinstance(clip, (str, Path)):
        assert w.files.load(clip, cset), w.errors_shown
    else:
        w.doc.load(clip, cset)
    wait_solved(app, w)
    return w, warm


def wait_solved(app: QApplication, w: MainWindow, timeout: float = 120.0) -> None:
    wait_until(app, lambda: not w.solver.busy and not w.doc.pending.any(), timeout)


def circle(start: np.ndarray, n: int) -> list[np.ndarray]:
    """n points round a circle through `start` (one turn per 60 moves)."""
    a = 2 * np.pi * np.arange(1, n + 1) / 60
    return [start + RADIUS_PX * np.array([np.cos(x) - 1.0, np.sin(x)]) for x in a]


def drag_paced(
    app, w: MainWindow, log: DrawLog, moves: int
) -> tuple[dict[str, list[float]], list[float]]:
    """Paced moves; returns their timings (`DrawLog.timings`) and when each was sent."""
    view = w.view
    start = grab_elbow(app, w, log)
    left = Qt.MouseButton.LeftButton
    sent = []
    for xy in circle(start, moves):
        rev0 = w.doc.revision
        sent.append(time.perf_counter())
        send_mouse(view, QEvent.Type.MouseMove, xy, left)
        wait_until(app, lambda r=rev0: w.doc.revision > r, 5)
        rev = w.doc.revision
        wait_until(app, lambda r=rev, t=sent[-1]: log.first_drawn(r, t) is not None, 10)
    release(app, w, xy)
    return log.timings(sent), sent


def drag_streamed(
    app, w: MainWindow, log: DrawLog, moves: int
) -> tuple[dict[str, list[float]], float]:
    """Moves at 60 Hz; returns the moves' timings (`DrawLog.timings`) and release -> solved."""
    view = w.view
    start = grab_elbow(app, w, log)
    left = Qt.MouseButton.LeftButton
    path = circle(start, moves)
    sent: list[float] = []
    timer = QTimer()
    timer.setTimerType(Qt.TimerType.PreciseTimer)

    def tick() -> None:
        if len(sent) < len(path):
            sent.append(time.perf_counter())
            send_mouse(view, QEvent.Type.MouseMove, path[len(sent) - 1], left)
        else:
            timer.stop()

    timer.timeout.connect(tick)
    timer.start(17)
    wait_until(app, lambda: len(sent) == len(path) and not timer.isActive(), 60)
    last_rev = w.doc.revision
    wait_until(app, lambda: log.first_drawn(last_rev, sent[-1]) is not None, 10)
    times = log.timings(sent)
    t_release = time.perf_counter()
    release(app, w, path[-1])
    return times, time.perf_counter() - t_release


def grab_elbow(app, w: MainWindow, log: DrawLog) -> np.ndarray:
    """Press on the elbow goal's marker and move past the drag threshold (untimed); returns
    where the mouse is, the drag under way."""
    w.doc.set_frame(DRAG_FRAME)
    app.processEvents()
    xy = w.view.project_clip_points(scene.goal_world(w.doc, ELBOW, 0)[None])[0]
    send_mouse(w.view, QEvent.Type.MouseButtonPress, xy, Qt.MouseButton.LeftButton)
    rev = w.doc.revision
    xy = xy + np.array([0.0, -START_PX])
    send_mouse(w.view, QEvent.Type.MouseMove, xy, Qt.MouseButton.LeftButton)
    wait_until(app, lambda: w.doc.revision > rev, 5)
    wait_until(app, lambda: log.first_drawn(w.doc.revision, 0.0) is not None, 10)
    return xy


def release(app, w: MainWindow, xy) -> None:
    send_mouse(w.view, QEvent.Type.MouseButtonRelease, xy, Qt.MouseButton.NoButton)
    wait_solved(app, w)


def loop_latency_during_solves(app, w: MainWindow, solves: int) -> tuple[list[float], list[float]]:
    """Lateness (ms) of every 5 ms tick while whole-clip re-solves run, and each solve's time."""
    late: list[float] = []
    last = [time.perf_counter()]
    timer = QTimer()
    timer.setTimerType(Qt.TimerType.PreciseTimer)

    def tick() -> None:
        now = time.perf_counter()
        late.append(max(0.0, (now - last[0]) * 1e3 - TICK_MS))
        last[0] = now

    timer.timeout.connect(tick)
    seconds = []
    for _ in range(solves):
        app.processEvents()
        t = time.perf_counter()
        last[0] = t
        timer.start(TICK_MS)
        w.actions.set_preserve(not w.doc.cset.preserve_joint_angles)
        wait_solved(app, w)
        timer.stop()
        seconds.append(time.perf_counter() - t)
    return late, seconds


def stats(values_ms: list[float]) -> str:
    v = np.asarray(values_ms)
    return f"median {np.median(v):.1f} ms, max {v.max():.1f} ms (n={v.size})"


def frame_cost(app, w: MainWindow, log: DrawLog, n: int = 20) -> tuple[list[float], list[float]]:
    """ms from asking the view to repaint (nothing new) to the frame on screen: the floor
    under every figure above on this display (the whole window is composed per frame); and of
    that, the ms from the end of the view's paintGL to the frame swapped (the composition of
    the top-level window and the swap)."""
    out, composed = [], []
    for _ in range(n):
        count, painted = len(log.drawn), len(log.painted)
        t = time.perf_counter()
        w.view.update()
        wait_until(app, lambda c=count: len(log.drawn) > c, 5)
        out.append(1e3 * (log.drawn[-1][0] - t))
        if len(log.painted) > painted:
            composed.append(1e3 * (log.drawn[-1][0] - log.painted[-1][0]))
        time.sleep(0.02)
    return out, composed


def print_drag(name: str, timings: dict[str, list[float]]) -> None:
    print(f"  drag, moves {name}:")
    print(f"    move -> preview in the document:  {stats(timings['previewed'])}")
    print(f"    move -> pose painted (paintGL):   {stats(timings['painted'])}")
    print(f"    move -> pose on screen (swapped): {stats(timings['drawn'])}")


def print_latency(app, w: MainWindow, solves: int) -> None:
    late, seconds = loop_latency_during_solves(app, w, solves)
    print(f"  event-loop lateness during whole-clip re-solves: {stats(late)}")
    print(f"    re-solve wall times: {', '.join(f'{s:.2f}' for s in seconds)} s")


def close(w: MainWindow) -> None:
    w.undo_stack.setClean()
    w.solver.shutdown()
    w.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=120, help="mouse moves per drag")
    ap.add_argument("--solves", type=int, default=4, help="whole-clip re-solves per clip")
    ap.add_argument("--no-long", action="store_true", help="skip the CMU jump latency run")
    args = ap.parse_args()
    QCoreApplication.setAttribute(Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QApplication(sys.argv[:1])

    demo = resource_path("demo_dance.bvh"), resource_path("demo_constraints.json")
    w, warm = open_window(app, *demo)
    log = DrawLog(w)
    view = w.view
    print(f"demo dance, window 1280x800, 3D view {view.width()}x{view.height()} px")
    print(f"  warm-up (window -> solver ready): {warm:.2f} s")
    floor, composed = frame_cost(app, w, log)
    print(f"  a frame with nothing new, update -> on screen: {stats(floor)}")
    print(f"    of which paintGL done -> swapped (composition): {stats(composed)}")
    log.stages.timing_listeners = True
    paced, sent = drag_paced(app, w, log, args.moves)
    log.stages.timing_listeners = False
    print_drag("paced (the next once drawn)", paced)
    print("    breakdown of a paced move (medians of each step; steps on the preview thread")
    print("    overlap the rest of the move's handling on the UI thread):")
    for name, v in log.stages.breakdown(sent).items():
        if v:
            if name.startswith("paints"):
                print(f"      {name + ':':44s} mean {np.mean(v):.2f}  (n={len(v)})")
            else:
                print(f"      {name + ':':44s} {np.median(v):5.1f} ms  (n={len(v)})")
    cpu = log.stages.solve_cpu_ms
    print(f"    the preview thread's CPU time per solve: {stats(cpu)}")
    print("    the document's listeners during it (median ms per event, UI thread):")
    for (event, name), v in sorted(log.stages.listener_ms.items()):
        if event in ("set", "preview"):
            print(f"      {event:8s} {name:24s} {np.median(v):5.2f} ms  (n={len(v)})")
    streamed, solved = drag_streamed(app, w, log, args.moves)
    print_drag("at 60 Hz", streamed)
    print(f"  release -> range re-solved: {1e3 * solved:.0f} ms")
    print(f"  previews drawn {w.solver.previews_shown}, preparations {w.solver.cache.built}")
    prepare, solve = np.array(log.preview_ms).T
    print(f"  preview thread: prepare_edit {stats(prepare)}; solve_frame {stats(solve)}")
    print_latency(app, w, args.solves)
    close(w)

    if not args.no_long and DEFAULT_CLIPS[0].exists():
        clip = read_bvh(DEFAULT_CLIPS[0])
        w, _ = open_window(app, clip, constraint_set_from_dict(reference_set(clip)))
        print(f"{DEFAULT_CLIPS[0].name}, {clip.n_frames} frames, the reference set")
        print_latency(app, w, args.solves)
        close(w)
    return 0


if __name__ == "__main__":
    sys.exit(main())
