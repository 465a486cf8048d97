"""The work of each `defmove` subcommand; `solver.cli.main` parses arguments and maps errors to
exits."""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import logging
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from solver.cli.main import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_OK, print_json
from solver.errors import InputError

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Iterator

    from solver.cli.pipeline import EditOptions
    from solver.clip import HeldWarning
    from solver.contacts.cli import PlantOptions
    from solver.sets.model import ConstraintSet


# ------------------------------------------------------------------------------------- info
def clip_summary(path: str, units: str = "auto", up: str = "auto") -> dict:
    """The `info --json` object for the clip at `path`."""
    from solver.files.bvh import read_bvh
    from solver.files.units import clip_units
    from solver.names.hanim import hanim_names

    clip = read_bvh(path)
    info = clip_units(
        clip,
        override_units=None if units == "auto" else units,
        override_up=None if up == "auto" else up,
    )
    sk = clip.skeleton
    hanim = hanim_names(sk.names)
    return {
        "frames": clip.n_frames,
        "frame_time": clip.frame_time,
        "units": info.name,
        "up": info.up,
        "joints": [
            {
                "name": j.name,
                "hanim": hanim[i],
                "parent": sk.names[j.parent] if j.parent >= 0 else None,
                "channels": list(j.channels),
            }
            for i, j in enumerate(sk.joints)
        ],
    }


def run_info(args: argparse.Namespace) -> int:
    summary = clip_summary(args.clip, args.clip_units, args.up)
    if args.json:
        print_json(summary)
        return EXIT_OK
    n_ch = sum(len(j["channels"]) for j in summary["joints"])
    fps = 1.0 / summary["frame_time"]
    print(f"{args.clip}")
    print(
        f"  {summary['frames']} frames at {summary['frame_time']:g} s ({fps:.3f} fps), "
        f"{len(summary['joints'])} joints, {n_ch} channels, units {summary['units']}, "
        f"up {summary['up']}"
    )
    width = max(len(j["name"]) for j in summary["joints"])
    for j in summary["joints"]:
        hanim = j["hanim"] or "-"
        print(f"  {j['name']:<{width}}  {hanim:<20}  {' '.join(j['channels'])}")
    return EXIT_OK


# ------------------------------------------------------------------------------------- apply
def run_apply(args: argparse.Namespace) -> int:
    from solver.cli.pipeline import EditOptions, apply_files
    from solver.contacts.cli import plant_options

    plant = plant_options(args)  # thresholds refused before anything is read

    show = getattr(args, "progress", None)
    progress = PhaseProgress() if (show is None and _stderr_is_tty()) or show else None
    try:
        options = EditOptions(
            args.output,
            args.report,
            args.clip_units,
            set_path=args.set,
            up=args.up,
            plant_feet=plant or False,
        )
        summary = apply_files(args.clip, options, progress)
    finally:
        if progress is not None:
            progress.close()
    print(
        f"wrote {summary.output}: {summary.solved_frames} of {summary.frames} frames solved "
        f"in {summary.solve_seconds:.2f} s",
        file=sys.stderr,
    )
    return EXIT_OK


# ------------------------------------------------------------------------------------- validate
def run_validate(args: argparse.Namespace) -> int:
    from solver.cli.pipeline import load_set

    cset = load_set(args.set)
    levels = sorted({c.priority for c in cset.constraints})
    where = ""
    if args.clip:
        from solver.files.bvh import read_bvh
        from solver.sets.binding import bind_constraint_set

        bind_constraint_set(cset, read_bvh(args.clip), path=args.set)
        where = f" and matches {args.clip}"
    print(
        f"{args.set}: valid{where}: {len(cset.constraints)} constraints on "
        f"{len(levels)} priority levels"
    )
    return EXIT_OK


# ------------------------------------------------------------------------------------- contacts
def run_contacts(args: argparse.Namespace) -> int:
    from solver.contacts.cli import run_contacts as run

    return run(args)


# ------------------------------------------------------------------------------------- convert
def run_convert(args: argparse.Namespace) -> int:
    from solver.cli.pipeline import convert_file

    fmt, frames = convert_file(args.clip, args.output, args.clip_units, args.up)
    print(f"wrote {args.output}: {frames} frames as {fmt}", file=sys.stderr)
    return EXIT_OK


# ------------------------------------------------------------------------------------- batch
def _batch_job(
    clip: str,
    set_path: str,
    set_text: str,
    output: str,
    report: str | None,
    units: str,
    up: str = "auto",
    plant_feet: bool | PlantOptions = False,
):
    """Runs in a worker process: returns ("ok", summary, warnings) or ("bad"/"internal",
    message, warnings), `warnings` the clip's (`job_warnings`), for the batch to print.
    `set_text` is the set as the batch read it once (`set_path` names it in messages), parsed
    once per worker (`worker_set`)."""
    from solver.cli.pipeline import EditOptions, apply_set

    def edit(cset: ConstraintSet, options: EditOptions):
        return apply_set(clip, cset, options)

    options = EditOptions(output, report, units, set_path=set_path, up=up, plant_feet=plant_feet)
    return run_job(edit, clip, set_text, options)


def run_job(
    edit: Callable[[ConstraintSet, EditOptions], object],
    clip: str,
    set_text: str,
    options: EditOptions,
) -> tuple:
    """One clip of a batch, local (`_batch_job`) or on a Dask worker (`cluster_job`), which
    differ in `edit`: the set parsed once per worker process (`worker_set`, named by
    `options.set_path` in messages), `edit(cset, options)` called, and ("ok", what it returned,
    warnings) or ("bad"/"internal", message, warnings) returned (`job_failure`), `warnings` the
    clip's held meanwhile (`job_warnings`)."""
    from solver.cli.pipeline import worker_set
    from solver.clip import held_warnings

    with held_warnings() as held:
        try:
            cset = worker_set(set_text, options.set_path)
            done = "ok", edit(cset, options)
        except Exception as exc:
            done = job_failure(clip, exc)
    return (*done, job_warnings(held))


def job_warnings(held: Iterable[HeldWarning]) -> tuple[tuple[str | None, str, bool], ...]:
    """A batch job's warnings (`solver.clip.held_warnings`: those of a set that bound, the
    clip's units guessed...) as the batch prints them (`BatchWarnings`): (the clip's name, the
    text, about the set whatever the clip), text only, as a Dask task returns. (A Dask task
    puts before them the lines `logged_warnings` took, as (None, line, False).)"""
    return tuple((w.clip.source or "clip", w.text, w.about_set) for w in held)


_LOGGED: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar(
    "solver.cli.commands._LOGGED", default=None
)


class _LoggedWarnings(logging.Handler):
    """On the `solver` logger while a job takes its warnings (`logged_warnings`), the logger's
    records then propagating no further: a warning logged in that job's thread goes to the
    job's list, as `defmove`'s logging prints it but for "defmove: "; any other record goes on
    to the root logger's handlers, as it would have propagated."""

    def __init__(self) -> None:
        super().__init__()
        self.jobs = 0  # taking their warnings now (a Dask worker may run tasks in threads)
        self.propagated = True  # the logger's own setting, put back when no job takes them
        self.guard = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        held = _LOGGED.get()
        if held is not None and record.levelno >= logging.WARNING:
            held.append(record.getMessage())
        else:
            logging.getLogger().handle(record)


_TAKER = _LoggedWarnings()


@contextlib.contextmanager
def logged_warnings() -> Iterator[list[str]]:
    """The warnings the solver's loggers give in this thread inside the block (the BVH
    reader's: a `Frames:` count that disagrees with the rows, a missing OFFSET), in order, as
    text, instead of on this process's stderr: a Dask worker's stderr is not the command's, so
    `cluster_job` sends them back with the clip's result. (A local batch's workers print theirs
    on the command's stderr, with its logging.) The `solver` logger is as it was once no job
    is inside the block."""
    from solver.clip import collecting

    log = logging.getLogger("solver")
    with _TAKER.guard:
        if _TAKER.jobs == 0:
            _TAKER.propagated, log.propagate = log.propagate, False
            log.addHandler(_TAKER)
        _TAKER.jobs += 1
    try:
        with collecting(_LOGGED) as held:
            yield held
    finally:
        with _TAKER.guard:
            _TAKER.jobs -= 1
            if _TAKER.jobs == 0:
                log.removeHandler(_TAKER)
                log.propagate = _TAKER.propagated


class BatchWarnings:
    """Prints the warnings batch's jobs send back, as `defmove apply` logs them: each clip's
    when its job has finished, and a warning about the set whatever the clip (a goal in its
    effector's own frame) once per batch, naming the set only. A warning of no clip (None: a
    line a Dask worker logged, `logged_warnings`) is said as logged."""

    def __init__(self, bar: ProgressBar):
        self.bar = bar
        self.said: set[str] = set()

    def say(self, warnings: tuple[tuple[str | None, str, bool], ...]) -> None:
        for clip, text, about_set in warnings:
            if clip is None:
                self.bar.say(f"defmove: {text}")
            elif not about_set:
                self.bar.say(f"defmove: {clip}: {text}")
            elif text not in self.said:
                self.said.add(text)
                self.bar.say(f"defmove: {text}")


def job_failure(clip: str, exc: Exception) -> tuple[str, str]:
    """A batch job's failure as batch reports it: ("bad", message) for bad input (exit 2),
    ("internal", message) for anything else (exit 1); the message names the clip."""
    if isinstance(exc, InputError):
        # Name the clip when the message names another file (the set, the output).
        same = exc.path is not None and os.fspath(exc.path) == os.fspath(clip)
        return "bad", str(exc) if same else f"{clip}: {exc}"
    return "internal", f"{clip}: internal error: {type(exc).__name__}: {exc}"


_PR_SET_PDEATHSIG = 1  # linux/prctl.h
_STOP_SIGNALS = tuple(
    getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)
)


def _worker_start(parent: int) -> None:
    """The first thing every batch worker runs (the pool's initializer).

    Ctrl-C is the parent's to handle (a terminal sends it to the whole process group): ignored.
    SIGTERM and SIGHUP take their default action and end the worker at once wherever it is,
    except inside an output's final rename (`solver.files.atomic.signals_deferred`), which they
    wait for: a worker stopped or orphaned at any moment leaves no partial output and no
    temporary file. The worker dies with its parent: on Linux the kernel sends it SIGTERM when
    the parent dies (prctl PR_SET_PDEATHSIG); everywhere a thread checks five times a second
    that the parent is still there.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for signum in _STOP_SIGNALS:
        if signum != signal.SIGINT:
            signal.signal(signum, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):  # blocked by the parent while it started the pool
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    _set_parent_death_signal(signal.SIGTERM)
    if os.getppid() != parent:  # the parent died before prctl took effect: nobody would say
        os._exit(EXIT_INTERNAL)
    _watch_parent(parent)


def _set_parent_death_signal(signum: int) -> bool:
    """Linux: have the kernel send `signum` to this process when its parent dies."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        prctl = ctypes.CDLL(None, use_errno=True).prctl
        prctl.argtypes = [ctypes.c_int, *[ctypes.c_ulong] * 4]
        prctl.restype = ctypes.c_int
        return prctl(_PR_SET_PDEATHSIG, signum, 0, 0, 0) == 0
    except (OSError, AttributeError):  # no libc prctl: the watch thread does it alone
        return False


def _watch_parent(parent: int) -> None:
    """A daemon thread that ends this process once `parent` is no longer its parent."""
    from solver.files import atomic

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        with atomic.PUBLISH_LOCK:  # never between an output's temporary name and its rename
            os._exit(EXIT_INTERNAL)

    thread = threading.Thread(target=watch, name="defmove-parent-watch", daemon=True)
    # Started with the stop signals blocked, which it inherits: they stay the main thread's,
    # whose mask signals_deferred controls.
    with atomic.signals_blocked():
        thread.start()


def _pool_context():
    """Workers that are this process's own children (what they watch): fork on Linux (Python's
    default there before 3.14), spawn elsewhere; never forkserver, whose children are not ours."""
    import multiprocessing

    return multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """SIGTERM to every worker: they end at once (see `_worker_start`). The executor has no
    public list of its processes: `_processes` (pid -> Process) in every Python since 3.2."""
    try:
        processes = list((getattr(pool, "_processes", None) or {}).values())
    except RuntimeError:  # changed size while read: the pool is tearing itself down
        processes = []
    for process in processes:
        with contextlib.suppress(Exception):  # already gone
            process.terminate()


def _file_state(path: str | None) -> tuple[int, int, int, int] | None:
    try:
        st = os.stat(path) if path else None
    except OSError:
        return None
    return None if st is None else (st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size)


def _stderr_is_tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed
        return False


class ProgressBar:
    """A one-line progress bar on stderr (plain lines when stderr is not a terminal).

    `interval`: the least seconds between two lines drawn before the end (0: every step), for
    work that reports often (`apply`'s solve and writing)."""

    def __init__(self, total: int, stream=None, interval: float = 0.0):
        stream = sys.stderr if stream is None else stream
        self.total, self.done, self.stream = total, 0, stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.start = time.perf_counter()
        self.interval, self.drawn_at = interval, -float("inf")

    def step(self, label: str) -> None:
        self.update(self.done + 1, label)

    def update(self, done: int, label: str) -> None:
        self.done = done
        now = time.perf_counter()
        if done < self.total and now - self.drawn_at < self.interval:
            return
        self.drawn_at = now
        frac = self.done / max(self.total, 1)
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        line = f"[{bar}] {self.done}/{self.total} {label}"
        if self.tty:
            self.stream.write("\r\x1b[2K" + line)
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def say(self, line: str) -> None:
        """`line` on a line of its own (on a terminal the bar's line, cleared first, is drawn
        again at the next step)."""
        self.stream.write(("\r\x1b[2K" if self.tty else "") + line + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the bar's line when it stops before the end (an interrupt)."""
        if self.tty and 0 < self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()


class PhaseProgress:
    """`apply`'s progress (`solver.cli.pipeline.Progress`): a `ProgressBar` per phase, redrawn
    at most 10 times a second on a terminal, once a second in plain lines (`--progress` into a
    file or a pipe)."""

    LABELS: ClassVar = {"reading": "MB read", "solving": "frames solved", "writing": "rows written"}
    MB: ClassVar = {"reading"}  # counted in bytes, shown in MB (a clip under 1 MB shows none)

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.phase: str | None = None
        self.bar: ProgressBar | None = None

    def __call__(self, phase: str, done: int, total: int) -> None:
        if phase in self.MB:
            done, total = done >> 20, total >> 20
        if total <= 0:  # nothing to do in this phase (no frame to solve)
            return
        if phase != self.phase or self.bar is None or self.bar.total != total:
            self.close()
            self.phase = phase
            self.bar = ProgressBar(total, self.stream)
            self.bar.interval = 0.1 if self.bar.tty else 1.0
        self.bar.update(done, self.LABELS.get(phase, phase))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_batch(args: argparse.Namespace) -> int:
    from solver.cli.main import interrupted_status, was_interrupted
    from solver.cli.pipeline import batch_outputs

    clips = [os.fspath(c) for c in args.clips]
    # Every output-path mistake is refused before anything is read or started.
    outputs = batch_outputs(
        args.set, clips, args.output_dir, args.reports, getattr(args, "format", "bvh")
    )
    # What each output was before: after an interrupt, an output that a worker replaced before
    # it could report is still counted as written.
    before = [(_file_state(out), _file_state(report)) for out, report in outputs]
    bar = ProgressBar(len(clips))
    results: dict[int, tuple[str, str]] = {}  # clip index -> ("ok" | "bad" | "internal", text)
    try:
        _prepare_and_run(args, clips, outputs, bar, results)
    except (KeyboardInterrupt, Exception) as exc:  # the workers are stopped already
        # Ctrl-C, SIGTERM or SIGHUP, also when a library turned its KeyboardInterrupt into
        # another error; any other error is the command's failure.
        if not (isinstance(exc, KeyboardInterrupt) or was_interrupted()):
            raise
        bar.close()
        print("defmove: interrupted", file=sys.stderr)
        _interrupted_summary(clips, outputs, before, results, Path(args.output_dir))
        return interrupted_status()
    ok = sum(1 for status, _ in results.values() if status == "ok")
    print(f"{ok} of {len(clips)} clips written to {Path(args.output_dir)}", file=sys.stderr)
    _print_failures(results)
    if any(status == "internal" for status, _ in results.values()):
        return EXIT_INTERNAL
    return EXIT_BAD_INPUT if ok < len(clips) else EXIT_OK


def _prepare_and_run(args, clips, outputs, bar, results) -> None:
    from solver.cli.pipeline import read_set

    on_cluster = bool(getattr(args, "cluster", None) or getattr(args, "scheduler", None))
    if on_cluster:  # batch on Dask: solver/cli/cluster.py
        from solver.cli.cluster import check_options

        check_options(args)  # e.g. no Dask: refused (exit 2) before anything is read
    # Read once: a bad set is refused (a misspelt field warned of) before any clip is touched,
    # and the workers get this text, not the file (which may be replaced meanwhile).
    args.set_text = read_set(args.set)[0]
    from solver.contacts.cli import plant_options

    args.plant_options = plant_options(args) or False  # and bad thresholds
    out_dir = Path(args.output_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder: {exc.strerror or exc}", str(out_dir)) from None
    if on_cluster:
        from solver.cli.cluster import run_on_cluster

        run_on_cluster(args, clips, outputs, bar, results)
        return
    # --jobs is at least 1 (argparse), and so are the cores and the clips (one or more).
    jobs = min(args.jobs or os.cpu_count() or 1, len(clips))
    _run_jobs(args, clips, outputs, jobs, bar, results)


def _interrupted_summary(clips, outputs, before, results, out_dir: Path) -> None:
    """The clips written (reported by their worker, or whose output a worker replaced before it
    was stopped), those not written, and the failures so far."""
    names = [Path(c).name for c in clips]
    written, stopped = [], []
    for i, (out, report) in enumerate(outputs):
        if i in results:
            if results[i][0] == "ok":
                written.append(names[i])
        elif _file_state(out) not in (None, before[i][0]):
            new_report = report is None or _file_state(report) not in (None, before[i][1])
            written.append(names[i] if new_report else f"{names[i]} (without its report)")
        else:
            stopped.append(names[i])
    listed = f": {', '.join(written)}" if written else ""
    print(f"{len(written)} of {len(clips)} clips written to {out_dir}{listed}", file=sys.stderr)
    if stopped:
        print(f"not written (interrupted): {', '.join(stopped)}", file=sys.stderr)
    _print_failures(results)


def _print_failures(results: dict[int, tuple[str, str]]) -> None:
    for i in sorted(results):
        status, message = results[i]
        if status != "ok":
            print(f"defmove: failed: {message}", file=sys.stderr)


def _run_jobs(args, clips, outputs, jobs, bar, results) -> None:
    """Solve every clip in `jobs` worker processes, filling `results` as they finish. On any
    exception (an interrupt) the workers are stopped before it propagates."""
    from solver.files.atomic import signals_blocked

    pool = ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=_pool_context(),
        initializer=_worker_start,
        initargs=(os.getpid(),),
    )
    try:
        futures = {}
        # The pool's threads (and the workers, which unblock them) start with the stop signals
        # blocked: a signal then always reaches the main thread, whose wait it interrupts at
        # once (taken by another thread, it would wait for the next clip to finish).
        with signals_blocked():
            for i, (clip, (out, report)) in enumerate(zip(clips, outputs, strict=True)):
                fut = pool.submit(
                    _batch_job,
                    clip,
                    args.set,
                    args.set_text,
                    out,
                    report,
                    args.clip_units,
                    args.up,
                    getattr(args, "plant_options", False),
                )
                futures[fut] = i
        warnings = BatchWarnings(bar)
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                status, payload, said = fut.result()
            except Exception as exc:  # the worker process itself died
                status, payload, said = "internal", f"{clips[i]}: worker failed: {exc}", ()
            warnings.say(said)
            results[i] = (status, payload if status != "ok" else "")
            bar.step(f"{Path(clips[i]).name} {'ok' if status == 'ok' else 'FAILED'}")
    except BaseException:
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
