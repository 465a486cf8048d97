"""`defmove batch --cluster local[:N]` and `--scheduler tcp://HOST:PORT`: batch on Dask's
distributed scheduler instead of local processes (issue 12, part 2; ../shared/specs/cli.md).

- One task per clip. The client reads each clip and sends its bytes with the task; the worker
  runs the local batch's own per-clip edit (`solver.cli.pipeline.edit_clip_bytes`) and returns
  the output's bytes (and the report's, with `--reports`) and the clip's warnings, its
  reader's too (`cluster_job`); the client writes them atomically (`solver.files.atomic`) and
  prints the warnings as the local batch does. Workers read and write no file: no shared file
  system is needed, only the same version of DefMove installed on every machine.
- A clip that fails is returned as a value, not raised: bad input ("bad", exit 2) and internal
  failures alike are reported once and never retried. A worker that dies (killed, its machine
  lost) fails no clip: the scheduler gives its tasks to another worker (Dask's rescheduling; a
  task whose workers died more than `distributed.scheduler.allowed-failures` times, 3 by
  default, fails as "worker failed"). A task's result is taken once: every output is written
  once, whole.
- At most a few tasks per worker thread are in flight: the client reads the next clip as one
  finishes, so neither it nor the scheduler holds a whole library's bytes.
- Ctrl-C / SIGTERM (`solver.cli.main`'s handling): the tasks are cancelled, a LocalCluster this
  command started is closed (its workers stopped at once), the command exits 130 / 143 with
  batch's summary of what was written. Outputs are written by this process only, atomically:
  none is ever partial. While the cluster starts (or the scheduler is reached) a signal waits
  until it is up, then stops it.
- Dask is an optional extra (`pip install "defmove[cluster]"`): this module imports it only
  inside the functions that use it, and says how to install it when it is missing.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import os
import queue
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

from solver.errors import InputError

INSTALL_HINT = 'pip install "defmove[cluster]"'
_POLL_S = 0.1  # how often the waiting main thread wakes (a signal is handled within this)
_CONNECT_TIMEOUT = "10s"  # reaching an existing scheduler
_CLOSE_TIMEOUT = 10  # closing a LocalCluster


# ------------------------------------------------------------------------------- options
def cluster_spec(text: str) -> int:
    """`--cluster local[:N]`: the number of local workers (`local`: one per core)."""
    kind, sep, count = text.partition(":")
    if kind != "local":
        raise argparse.ArgumentTypeError(f"expected local or local:N, got {text!r}")
    if not sep:
        return max(1, os.cpu_count() or 1)
    try:
        n = int(count)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"local:N needs a whole number N >= 1, got {text!r}")
    return n


def scheduler_address(text: str) -> str:
    """`--scheduler tcp://HOST:PORT` (any address Dask's Client takes: tls://…, HOST:PORT)."""
    rest = text.partition("://")[2] if "://" in text else text
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        raise argparse.ArgumentTypeError(f"expected tcp://HOST:PORT, got {text!r}")
    return text


def add_arguments(batch: argparse.ArgumentParser) -> None:
    """`batch`'s --cluster and --scheduler (one or the other)."""
    where = batch.add_mutually_exclusive_group()
    where.add_argument(
        "--cluster",
        type=cluster_spec,
        metavar="local[:N]",
        help="run on a local Dask cluster of N worker processes (default: one per core); "
        f"needs {INSTALL_HINT}",
    )
    where.add_argument(
        "--scheduler",
        type=scheduler_address,
        metavar="tcp://HOST:PORT",
        help=f"run on an existing Dask cluster (its scheduler's address); needs {INSTALL_HINT}",
    )


def check_options(args: argparse.Namespace) -> None:
    """Refuse (`InputError`, exit 2) before anything is read: `--jobs` with a cluster, and a
    cluster without Dask installed (saying how to install it)."""
    if getattr(args, "jobs", None) is not None:
        raise InputError(
            "--jobs is the number of local processes; with --cluster local:N give N workers, "
            "with --scheduler the cluster's workers do the work",
            None,
        )
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise InputError(
            f"--cluster and --scheduler need Dask's distributed scheduler, which is not "
            f"installed ({exc}): install it with {INSTALL_HINT} "
            '(or pip install "dask[distributed]")',
            None,
        ) from None


# ------------------------------------------------------------------------------- the worker
def dask_setup(worker=None) -> None:
    """Runs in each worker of a LocalCluster this command starts (a Dask preload): Ctrl-C is
    the client's to handle (a terminal sends it to the whole process group), SIGTERM ends the
    worker at once. (Outputs are the client's to write: a worker stopped anywhere leaves none.)
    """
    import signal

    with contextlib.suppress(ValueError):  # not the main thread: leave the signals as they are
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):  # blocked by the client while it started the cluster
        stop = {signal.SIGINT, signal.SIGTERM}
        if hasattr(signal, "SIGHUP"):
            stop.add(signal.SIGHUP)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, stop)


def cluster_job(
    data: bytes,
    clip: str,
    set_data: bytes,
    set_path: str,
    output: str,
    report: str | None,
    units: str,
    up: str,
    plant: dict | None,
):
    """One task, on a worker: ("ok", (output bytes, report bytes or None), warnings) or batch's
    ("bad" | "internal", message, warnings), `warnings` the clip's for the client to print
    (`job_warnings`, after the lines the solver logged meanwhile, `logged_warnings`: a worker's
    stderr is not the client's). Its arguments and result are bytes, text, tuples and dicts
    only, and the function itself is sent by value (`_ByValue`): the scheduler, which
    unpickles every task, needs Dask only, not DefMove. The set's bytes
    are decoded as `load_constraint_set` decodes them and parsed once per worker process
    (`worker_set`: the worker's DefMove is imported, not sent); `plant` is `PlantOptions`'
    fields (None: no --plant-feet)."""
    from solver.cli.commands import logged_warnings, run_job
    from solver.cli.pipeline import EditOptions, edit_clip_bytes
    from solver.contacts.cli import PlantOptions

    def edit(cset, options):
        edited = edit_clip_bytes(data, clip, cset, options)
        return edited.output, edited.report

    set_text = set_data.decode("utf-8-sig")
    plant_feet = False if plant is None else PlantOptions(**plant)
    options = EditOptions(output, report, units, set_path=set_path, up=up, plant_feet=plant_feet)
    with logged_warnings() as logged:  # the reader's: logged as it reads, before the others
        status, payload, said = run_job(edit, clip, set_text, options)
    return status, payload, (*((None, line, False) for line in logged), *said)


# ------------------------------------------------------------------------------- the client
def run_on_cluster(args, clips, outputs, bar, results) -> None:
    """Solve every clip on the cluster `args` names, filling `results` (clip index -> (status,
    message)) and stepping `bar` as batch's local path does. On any exception (an interrupt)
    the tasks are cancelled and a LocalCluster started here is closed before it propagates."""
    # The text batch read and validated once (`read_set`): the file may be replaced meanwhile.
    set_data = args.set_text.encode("utf-8")
    with _client(args) as client:
        _run_tasks(client, args, set_data, clips, outputs, bar, results)


@contextlib.contextmanager
def _client(args) -> Iterator[object]:
    """A Client of the cluster `args` names; a LocalCluster (of `--cluster`'s N workers, one
    thread each, on 127.0.0.1) started here is closed on the way out."""
    import dask
    from distributed import Client, LocalCluster

    from solver.files.atomic import signals_blocked

    verbose = bool(getattr(args, "verbose", False))
    quiet = logging.INFO if verbose else logging.ERROR  # a lost worker is no error of batch's
    for name in ("distributed", "bokeh", "tornado"):
        logging.getLogger(name).setLevel(quiet)
    # A task carries its clip's bytes: no warning for a large one.
    settings = {"distributed.admin.large-graph-warning-threshold": "2GB"}
    with dask.config.set(settings):
        cluster = client = None
        try:
            # Started whole or not at all: a signal meanwhile waits (a few seconds at most) and
            # then stops what was started (interrupted half-way, Dask's own exit handlers
            # would print tracebacks). Their threads inherit the block: a signal always goes
            # to this thread, and the workers unblock it (`dask_setup`).
            with signals_blocked():
                if args.cluster:
                    cluster = LocalCluster(
                        n_workers=args.cluster,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        scheduler_port=0,
                        dashboard_address=None,
                        silence_logs=quiet,
                        preload=[__name__],
                    )
                    client = Client(cluster)
                else:
                    client = _connect(Client, args.scheduler)
                if cluster is None:
                    _say_if_no_workers(client, args.scheduler)
            yield client
        except BaseException:
            if cluster is not None:  # an interrupt: its workers need not finish their clip
                _stop_workers(cluster)
            raise
        finally:
            # Closed whole too (a signal waits, at most the close's timeout): interrupted
            # half-way, Dask's exit handlers would wait for it and print tracebacks.
            with signals_blocked():
                if client is not None:
                    with contextlib.suppress(Exception):
                        client.close(timeout=_CLOSE_TIMEOUT)
                if cluster is not None:
                    with contextlib.suppress(Exception):
                        cluster.close(timeout=_CLOSE_TIMEOUT)


def _say_if_no_workers(client, address: str) -> None:
    with contextlib.suppress(Exception):
        if not client.nthreads():
            print(
                f"defmove: the scheduler {address} has no workers yet: the clips wait for one "
                f"(dask worker {address})",
                file=sys.stderr,
            )


def _stop_workers(cluster) -> None:
    """SIGTERM to the worker processes of a LocalCluster started here: they end at once (see
    `dask_setup`), holding no output. (`Nanny.pid`: the worker process's, None once it is gone.)"""
    import signal

    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(nanny, "pid", None)
        if pid:
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGTERM)


def _connect(client_class, address: str):
    try:
        return client_class(address, timeout=_CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise InputError(
            f"cannot reach the Dask scheduler: {exc} (start one with `dask scheduler` and "
            "workers with `dask worker ADDRESS`)",
            address,
        ) from None


def _run_tasks(client, args, set_data, clips, outputs, bar, results) -> None:
    from solver.cli.commands import BatchWarnings, job_failure
    from solver.cli.pipeline import write_edited
    from solver.files.atomic import signals_blocked
    from solver.files.bvh import read_bvh_bytes

    job = _ByValue(cluster_job)
    plant = getattr(args, "plant_options", False)
    plant = dataclasses.asdict(plant) if plant else None
    batch = uuid.uuid4().hex[:12]
    # (clip index, (status, payload)) of each finished task, put there by Dask's callback
    # thread, which also fetches the result: this thread makes no blocking call into Dask, where
    # a signal's KeyboardInterrupt would leave its event loop a callback that fails noisily.
    finished: queue.SimpleQueue[tuple[int, tuple]] = queue.SimpleQueue()
    running: dict[int, object] = {}  # clip index -> its future
    todo = iter(range(len(clips)))
    warnings = BatchWarnings(bar)
    window = _Window(client)
    with signals_blocked():
        window.refresh()

    def done(future, i: int) -> None:  # in Dask's callback thread
        finished.put((i, _outcome(future, clips[i])))
        window.refresh()

    def record(i: int, status: str, message: str = "") -> None:
        results[i] = (status, message)
        bar.step(f"{Path(clips[i]).name} {'ok' if status == 'ok' else 'FAILED'}")

    def submit_more() -> None:
        while len(running) < window.value:
            i = next(todo, None)
            if i is None:
                return
            out, report = outputs[i]
            try:
                data = read_bvh_bytes(clips[i])  # an unreadable clip fails here, like a job
            except InputError as exc:
                record(i, *job_failure(clips[i], exc))
                continue
            future = client.submit(
                job,
                data,
                clips[i],
                set_data,
                args.set,
                out,
                report,
                args.clip_units,
                args.up,
                plant,
                key=f"defmove-{batch}-{i}",
                pure=False,
            )
            del data
            running[i] = future
            future.add_done_callback(lambda f, i=i: done(f, i))

    try:
        submit_more()
        while running:
            try:
                i, (status, payload, said) = finished.get(timeout=_POLL_S)
            except queue.Empty:
                continue
            running.pop(i).release()
            warnings.say(said)
            if status == "ok":
                out, report = outputs[i]
                try:
                    write_edited(*payload, out, report)
                except InputError as exc:  # a folder we cannot write to
                    status, payload = job_failure(clips[i], exc)
            record(i, status, payload if status != "ok" else "")
            submit_more()
    except BaseException:
        _cancel(client, list(running.values()))
        raise


def _outcome(future, clip: str):
    """The task's (status, payload, warnings); a task the cluster could not run (its workers
    died too often, the scheduler went away) is the clip's internal failure. (Runs in Dask's
    callback thread; a task cancelled on an interrupt raises CancelledError, a BaseException.)"""
    try:
        return future.result()
    except BaseException as exc:
        return "internal", f"{clip}: worker failed: {type(exc).__name__}: {exc}", ()


class _ByValue:
    """`func` pickled by value (its code, not a reference to its module): the scheduler, which
    unpickles every task it is given, unpickles it without DefMove installed (it never calls
    it). What is pickled is `cloudpickle.loads` and the function's bytes."""

    def __init__(self, func) -> None:
        import cloudpickle

        module = sys.modules[func.__module__]
        cloudpickle.register_pickle_by_value(module)
        try:
            self.blob = cloudpickle.dumps(func)
        finally:
            cloudpickle.unregister_pickle_by_value(module)
        self.func = func

    def __call__(self, *args, **kwargs):
        return self.func(*args, **kwargs)

    def __reduce__(self):
        import cloudpickle

        return cloudpickle.loads, (self.blob,)


def _cancel(client, futures: list) -> None:
    if not futures:
        return
    with contextlib.suppress(Exception):
        client.cancel(futures, force=True)


class _Window:
    """How many tasks to keep in flight (`value`): twice the cluster's worker threads (at least
    4), asked of the scheduler at most once a second (workers may join or leave)."""

    def __init__(self, client) -> None:
        self.client, self.asked, self.value = client, -1.0, 4

    def refresh(self) -> None:
        now = time.monotonic()
        if now - self.asked >= 1.0:
            self.asked = now
            with contextlib.suppress(Exception):
                self.value = max(4, 2 * sum(self.client.nthreads().values()))
