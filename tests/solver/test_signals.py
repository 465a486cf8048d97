"""Real signals sent to real `defmove` processes at random moments (issues 13 and 9, "Faults").

- SIGINT at any moment from 0 ms on: once defmove's handling is installed (seen in
  /proc/PID/status, before the signal is sent), the command ends with "defmove: interrupted" and
  130, or completes; never a traceback. Before that the interpreter is still starting (CPython's
  own start-up, `site` and the editable install's finder, before defmove's first line): what
  happens there is CPython's, and is only counted.
- kill -9 of a running `batch`: no worker is alive 5 s later (nor holds its stderr), every output
  written over is the old file or the new complete one, no temporary file anywhere.
- SIGKILL in the middle of an output's write (apply, and the atomic write itself): old or new
  complete, never partial, nothing left behind.
- SIGINT and SIGTERM during `batch`: it stops within 0.5 s and says which clips were written;
  a SIGINT its caller ignores (`nohup`, a background job) stays ignored.

Trials use a fresh random draw on every run; a failure names the draw (seed and delay).
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from solver.files.bvh import read_bvh
from tests.conftest import SHARED_BVH
from tests.solver.processes import group_members, run_python

DEFMOVE = Path(sys.executable).parent / "defmove"
REPO = Path(__file__).resolve().parents[2]
DEMO_CLIP = REPO / "resources" / "demo_dance.bvh"  # 592 frames, 43 joints: 0.8 MB written
DEMO_SET = REPO / "resources" / "demo_constraints.json"  # solves 180 frames of the demo clip
SHORT = SHARED_BVH / "bandai_run_normal_001.bvh"
OLD = b"previous output\n"
SEED = random.randrange(2**32)


def rng(salt: str) -> random.Random:
    return random.Random(f"{SEED}-{salt}")


# ------------------------------------------------------------------------------ processes
def wait_group_gone(pgid: int, timeout: float) -> list[str]:
    """Wait up to `timeout` s for the group to be empty; return who is left."""
    end = time.monotonic() + timeout
    while (left := group_members(pgid)) and time.monotonic() < end:
        time.sleep(0.02)
    return left


def kill_group(pgid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, signal.SIGKILL)


def handling_installed(pid: int) -> bool:
    """defmove's signal handling is in place in `pid`: SIGTERM is caught (the interpreter itself
    catches only SIGINT) or, once the command has its status, ignored."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return True  # gone already: it got through start-up
    masks = dict(line.split(":\t", 1) for line in status.splitlines() if ":\t" in line)
    bit = 1 << (signal.SIGTERM - 1)
    return bool((int(masks["SigCgt"], 16) | int(masks["SigIgn"], 16)) & bit)


def start(args: list[object], **kw) -> subprocess.Popen:
    """`defmove ARGS` in a session of its own (its workers share its process group)."""
    return subprocess.Popen(
        [str(DEFMOVE), *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        **kw,
    )


def finish(proc: subprocess.Popen, timeout: float = 60) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        kill_group(proc.pid)
        proc.communicate()
        pytest.fail(f"defmove did not end within {timeout} s (seed {SEED})")
    return proc.returncode, out.decode(errors="replace"), err.decode(errors="replace")


def listing(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def expected_edit(tmp_path_factory) -> bytes:
    """What `apply` (and each batch job) writes for the demo clip and set."""
    out = tmp_path_factory.mktemp("reference") / "demo.bvh"
    done = subprocess.run(
        [str(DEFMOVE), "apply", DEMO_CLIP, DEMO_SET, "-o", out], capture_output=True, check=False
    )
    assert done.returncode == 0, done.stderr
    return out.read_bytes()


def demo_clips(folder: Path, n: int) -> list[Path]:
    folder.mkdir()
    clips = [folder / f"clip{i}.bvh" for i in range(n)]
    for clip in clips:
        clip.write_bytes(DEMO_CLIP.read_bytes())
    return clips


# ------------------------------------------------------------------------------ SIGINT
CALLBACK_INTERRUPTED = """
import os, signal, time, weakref
from solver.cli import main

main.install_signal_handlers()
main._state.phase = "command"


class Thing:
    pass


def callback(_ref):  # the signal's handler runs in here, as in Numba's type-cache clean-up
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(2_000_000):
        pass


thing = Thing()
ref = weakref.ref(thing, callback)
del thing
try:
    time.sleep(3)
    print("ran on")
except KeyboardInterrupt:
    print("interrupted", main.was_interrupted())
"""


def test_a_sigint_during_a_weakref_callback_still_interrupts_the_command():
    # A KeyboardInterrupt raised in a finaliser or a weakref callback cannot propagate: Python
    # printed it ("Exception ignored in ... Traceback ... KeyboardInterrupt") and the command
    # ran on (a random SIGINT trial below met it in Numba's _on_type_disposal).
    done = run_python(CALLBACK_INTERRUPTED, timeout=30)
    assert done.stdout.strip() == "interrupted True", (done.stdout, done.stderr)
    assert "Traceback" not in done.stderr and "Exception ignored" not in done.stderr


def test_sigint_at_any_moment_never_prints_a_traceback(tmp_path: Path):
    r = rng("sigint")
    clip = tmp_path / "clip.bvh"
    clip.write_bytes(SHORT.read_bytes())
    cset = tmp_path / "set.json"
    cset.write_text(
        '{"format": "defmove.constraints", "version": 1, "constraints": '
        '[{"name": "hold", "effector": "r_wrist", "priority": 1}]}'
    )
    out_bvh = tmp_path / "out.bvh"
    out_dir = tmp_path / "batch"
    commands = {
        "info": (["info", clip, "--json"], 0.4),
        "validate": (["validate", cset, "--clip", clip], 0.6),
        "apply": (["apply", clip, cset, "-o", out_bvh], 1.6),
        "batch": (["batch", cset, clip, SHORT, "-o", out_dir, "--jobs", "2"], 2.0),
    }
    handled = early = 0
    for trial in range(24):
        name = ("info", "validate", "apply", "batch")[trial % 4]
        args, length = commands[name]
        # Half the trials in the first 120 ms (start-up and imports), half anywhere in the run.
        delay = r.uniform(0, 0.12) if trial % 2 else r.uniform(0, length)
        out_bvh.write_bytes(OLD)
        proc = start(args)
        time.sleep(delay)
        ours = handling_installed(proc.pid)
        proc.send_signal(signal.SIGINT)
        code, stdout, stderr = finish(proc)
        what = f"{name} SIGINT at {delay * 1000:.0f} ms (seed {SEED}): {code}\n{stderr}"
        assert not group_members(proc.pid), what  # no worker left
        assert set(listing(tmp_path)) <= {"batch", "clip.bvh", "out.bvh", "set.json"}, what
        assert out_bvh.read_bytes() == OLD or read_bvh(out_bvh).n_frames == 24, what
        if out_dir.exists():  # only complete clips, no temporary file
            for written in listing(out_dir):
                assert read_bvh(out_dir / written).n_frames == 24, what
            for written in listing(out_dir):
                (out_dir / written).unlink()
        interrupted = code == 130 and "defmove: interrupted" in stderr.splitlines()
        completed = code == 0 and (name != "info" or stdout.rstrip().endswith("}"))
        if ours:
            handled += 1
            assert "Traceback" not in stderr, what
            assert interrupted or completed, what
        else:  # the interpreter's own start-up: the signal's default action or CPython's error
            early += 1
            assert interrupted or completed or code in (-signal.SIGINT, 1), what
    # Most moments are defmove's; the start-up window (about 25 ms here) catches a few.
    assert handled >= 14, (handled, early, SEED)


# ------------------------------------------------------------------------------ kill -9
def test_kill_9_of_batch_leaves_no_worker_and_only_complete_outputs(
    tmp_path: Path, expected_edit: bytes
):
    r = rng("kill-batch")
    clips = demo_clips(tmp_path / "clips", 4)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for trial in range(8):
        for clip in clips:  # every output exists: the batch writes over it
            (out_dir / clip.name).write_bytes(OLD)
        # From the workers' start to the last clip's write (the batch takes about 1.8 s).
        delay = r.uniform(0.05, 1.6)
        proc = start(["batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "2"])
        time.sleep(delay)
        proc.kill()
        proc.wait()
        left = wait_group_gone(proc.pid, 5.0)
        what = f"trial {trial}: kill -9 at {delay * 1000:.0f} ms (seed {SEED})"
        if left:
            kill_group(proc.pid)
        assert not left, f"{what}: workers still alive 5 s later: {left}"
        # No worker holds the parent's stderr either: it reads to its end at once.
        proc.stderr.read()
        proc.stdout.read()
        assert listing(out_dir) == [c.name for c in clips], what
        assert listing(tmp_path / "clips") == [c.name for c in clips], what
        for clip in clips:
            data = (out_dir / clip.name).read_bytes()
            assert data in (OLD, expected_edit), f"{what}: {clip.name} is neither old nor new"
        proc.stdout.close()
        proc.stderr.close()


# `defmove batch` whose workers cannot ask the kernel for a parent-death signal (as on systems
# without prctl): the watch thread alone must end them.
WITHOUT_PRCTL = """
import sys
import solver.cli.commands, solver.cli.main
solver.cli.commands._set_parent_death_signal = lambda signum: False
sys.exit(solver.cli.main.main(sys.argv[1:]))
"""


def test_workers_die_with_their_parent_without_prctl_too(tmp_path: Path):
    clips = demo_clips(tmp_path / "clips", 4)
    out_dir = tmp_path / "out"
    args = ["batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "2"]
    proc = subprocess.Popen(
        [sys.executable, "-c", WITHOUT_PRCTL, *map(str, args)],
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    end = time.monotonic() + 30
    while len(group_members(proc.pid)) < 3 and time.monotonic() < end:  # both workers started
        time.sleep(0.01)
    time.sleep(rng("no-prctl").uniform(0, 0.8))
    proc.kill()
    proc.wait()
    left = wait_group_gone(proc.pid, 5.0)
    if left:
        kill_group(proc.pid)
    assert not left, f"workers alive 5 s after their parent's kill -9: {left}"
    proc.stderr.close()
    for name in listing(out_dir):  # no temporary file, nothing partial
        assert read_bvh(out_dir / name).n_frames == read_bvh(DEMO_CLIP).n_frames


def test_kill_9_of_a_batch_worker_is_reported_and_leaves_nothing(
    tmp_path: Path, expected_edit: bytes
):
    # Enough clips that the one worker is still at work after the longest wait below (6 clips
    # took it about 1.5 s on a fast machine, and it was gone before the kill).
    clips = demo_clips(tmp_path / "clips", 24)
    out_dir = tmp_path / "out"
    proc = start(["batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "1"])
    worker = None
    end = time.monotonic() + 30
    while worker is None and time.monotonic() < end:
        children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
        worker = int(children[0]) if children else None
        time.sleep(0.01)
    assert worker is not None
    time.sleep(rng("kill-worker").uniform(0.2, 1.5))  # importing, solving or writing
    os.kill(worker, signal.SIGKILL)
    code, _, stderr = finish(proc)
    assert code == 1 and "Traceback" not in stderr, stderr
    assert "worker failed" in stderr, stderr
    assert not group_members(proc.pid)
    for name in listing(out_dir):
        assert (out_dir / name).read_bytes() == expected_edit, name


# ------------------------------------------------------------------------------ SIGKILL mid-write
# A fresh interpreter running `defmove` that sends itself SIGKILL at a chosen step of its output's
# atomic write (argv[1]): "write:K" in the K-th 64 KB piece of the data (the write is cut into
# pieces), "fsync" before the data is flushed, "named" just after the output has its name.
KILL_AT_STEP = """
import os, signal, sys
import solver.cli.main
step = sys.argv.pop(1)
real_write, real_fsync, real_replace = os.write, os.fsync, os.replace
pieces = []
def die():
    os.kill(os.getpid(), signal.SIGKILL)
def write(fd, data):
    if fd <= 2:
        return real_write(fd, data)
    pieces.append(1)
    if step == f"write:{len(pieces)}":
        real_write(fd, bytes(data[: 1 << 15]))
        die()
    return real_write(fd, bytes(data[: 1 << 16]))
def fsync(fd):
    if step == "fsync":
        die()
    real_fsync(fd)
def replace(*args, **kwargs):
    real_replace(*args, **kwargs)
    if step == "named":
        die()
os.write, os.fsync, os.replace = write, fsync, replace
sys.exit(solver.cli.main.main(sys.argv[1:]))
"""


def test_sigkill_during_apply_writing_over_an_output_leaves_old_or_new(
    tmp_path: Path, expected_edit: bytes
):
    r = rng("kill-apply")
    out_bvh = tmp_path / "out.bvh"
    pieces = -(-len(expected_edit) // (1 << 16))
    steps = [f"write:{r.randint(1, pieces)}", r.choice(["fsync", f"write:{pieces}"]), "named"]
    # And at random moments of a plain run: the solve, the formatting, the write.
    moments = [r.uniform(0.3, 1.8)]
    for trial in [*steps, *moments]:
        out_bvh.write_bytes(OLD)
        args = ["apply", DEMO_CLIP, DEMO_SET, "-o", out_bvh]
        if isinstance(trial, str):
            cmd = [sys.executable, "-c", KILL_AT_STEP, trial, *map(str, args)]
            proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, start_new_session=True)
            proc.communicate(timeout=60)
            assert proc.returncode == -signal.SIGKILL, trial
        else:
            proc = start(args)
            time.sleep(trial)
            proc.kill()
            finish(proc)
        what = f"SIGKILL at {trial} (seed {SEED})"
        assert listing(tmp_path) == ["out.bvh"], what  # no temporary file left
        data = out_bvh.read_bytes()
        assert data in (OLD, expected_edit), f"{what}: a partial output"
        if trial == "named":
            assert data == expected_edit
        elif isinstance(trial, str):
            assert data == OLD, what


# A loop of atomic writes of two different 4 MB contents over one file, stopped at random.
WRITE_LOOP = """
import sys
import solver.files.atomic as atomic
if sys.argv[2] == "named-temporary":  # the fallback where O_TMPFILE is missing
    atomic._open_unnamed = lambda folder: None
a, b = b"a" * (4 << 20), b"b" * (4 << 20)
sys.stdout.write("ready\\n"); sys.stdout.flush()
while True:
    atomic.atomic_write_bytes(sys.argv[1], a)
    atomic.atomic_write_bytes(sys.argv[1], b)
"""


@pytest.mark.parametrize(
    ("mode", "signum"),
    [
        ("unnamed", signal.SIGKILL),
        ("unnamed", signal.SIGTERM),
        ("named-temporary", signal.SIGTERM),
    ],
)
def test_a_signal_at_any_moment_of_atomic_writes_leaves_one_whole_file(
    tmp_path: Path, mode: str, signum: int
):
    """The target is always one whole content. SIGTERM (its default action, as in a batch
    worker) waits for the naming steps: nothing else is ever left. SIGKILL cannot wait: between
    the two system calls that name the complete file (link to a temporary name, rename over the
    target; microseconds) it leaves that complete file under its temporary name, which this
    loop of nothing but writes hits now and then; never anything partial."""
    r = rng(f"atomic-{mode}-{signum}")
    target = tmp_path / "out.bin"
    contents = {b"a" * (4 << 20), b"b" * (4 << 20)}
    strays = 0
    for trial in range(10):
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITE_LOOP, str(target), mode], stdout=subprocess.PIPE
        )
        assert proc.stdout.readline() == b"ready\n"
        delay = r.uniform(0, 0.12)
        time.sleep(delay)
        proc.send_signal(signum)
        proc.wait()
        proc.stdout.close()
        what = f"{mode} trial {trial}: signal {signum} at {delay * 1000:.1f} ms (seed {SEED})"
        assert proc.returncode == -signum, what
        others = [name for name in listing(tmp_path) if name != "out.bin"]
        if target.exists():
            assert target.read_bytes() in contents, f"{what}: a partial file"
        for name in others:
            assert signum == signal.SIGKILL, f"{what}: {name} left behind"
            assert name.startswith(".out.bin.") and name.endswith(".tmp"), f"{what}: {name}"
            assert (tmp_path / name).read_bytes() in contents, f"{what}: {name} is partial"
            (tmp_path / name).unlink()
            strays += 1
    assert strays <= 2, f"{strays} of 10 SIGKILLs landed between link and rename (seed {SEED})"


# ------------------------------------------------------------------------------ interrupted batch
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_batch_stops_at_once_and_says_what_was_written(
    tmp_path: Path, expected_edit: bytes, signum: int, status: int
):
    clips = demo_clips(tmp_path / "clips", 6)
    out_dir = tmp_path / "out"
    proc = start(["batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "2"])
    first = proc.stderr.readline().decode()  # one clip is written: the batch is under way
    assert " ok" in first, first
    sent = time.monotonic()
    proc.send_signal(signum)
    code, _, stderr = finish(proc)
    took = time.monotonic() - sent
    assert code == status, (code, first + stderr)
    assert took <= 0.5, f"{took:.2f} s to stop"
    assert "Traceback" not in stderr
    assert not group_members(proc.pid)
    lines = stderr.splitlines()
    assert "defmove: interrupted" in lines, stderr
    summary = next(line for line in lines if " clips written to " in line)
    count, _, rest = summary.partition(" of 6 clips written to ")
    written = rest.partition(": ")[2].split(", ") if ": " in rest else []
    assert int(count) == len(written) >= 1, summary
    not_written = []
    for line in lines:
        if line.startswith("not written (interrupted): "):
            not_written = line.split(": ", 1)[1].split(", ")
    assert sorted(written + not_written) == [c.name for c in clips], stderr
    assert listing(out_dir) == sorted(written), stderr  # no temporary file, nothing partial
    for name in written:
        assert (out_dir / name).read_bytes() == expected_edit, name


def test_a_batch_started_with_sigint_ignored_keeps_it_ignored(tmp_path: Path, expected_edit):
    """As `nohup` and a shell's background jobs ask: SIGINT inherited ignored is not Ctrl-C."""
    clips = demo_clips(tmp_path / "clips", 3)
    out_dir = tmp_path / "out"
    proc = start(
        ["batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "1"],
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    first = proc.stderr.readline().decode()
    assert " ok" in first, first
    proc.send_signal(signal.SIGINT)
    code, _, stderr = finish(proc)
    assert code == 0, first + stderr
    assert "interrupted" not in stderr
    assert listing(out_dir) == [c.name for c in clips], stderr
    for clip in clips:
        assert (out_dir / clip.name).read_bytes() == expected_edit, clip.name


# ------------------------------------------------------------------------------ the handler
class _Frame:
    """Stands in for the frame a signal interrupts: its code's file and function names, and
    the frame that called it."""

    def __init__(self, filename: str, name: str = "f", back: _Frame | None = None):
        self.f_code = type("Code", (), {"co_filename": filename, "co_name": name})()
        self.f_back = back


@pytest.fixture
def in_command(monkeypatch):
    """The handler's state as during a command of this process, restored after; yields the
    list of the signals `_deliver_later` was asked to send again."""
    from solver.cli import main

    state = main._state
    saved = (state.phase, state.pid, state.received)
    later: list[int] = []
    monkeypatch.setattr(main, "_deliver_later", later.append)
    state.phase, state.pid, state.received = "command", os.getpid(), None
    yield later
    state.phase, state.pid, state.received = saved


def test_an_interrupt_inside_importlib_is_delivered_again_later(in_command):
    """During the command the first signal raises KeyboardInterrupt where it lands, except in
    importlib's own functions (which the interpreter calls from C, where it was once printed
    as a bare traceback): there it is sent again a moment later."""
    from solver.cli import main

    main._on_signal(signal.SIGINT, _Frame("<frozen importlib._bootstrap>"))
    assert in_command == [signal.SIGINT] and main._state.received is None
    with pytest.raises(KeyboardInterrupt):
        main._on_signal(signal.SIGINT, _Frame(main.__file__))
    assert main._state.received == signal.SIGINT


def test_an_interrupt_inside_llvmlite_is_delivered_again_later(in_command):
    """Every process compiles with LLVM at its first kernel call (Numba's runtime module), cache
    or not. A KeyboardInterrupt raised in llvmlite there was printed as "Exception ignored" and
    lost in a ctypes callback (CI: a SIGINT 1058 ms into `apply`), or left an object half made
    whose finaliser printed a traceback at exit (890 ms). In llvmlite, and in what it calls, it
    is sent again a moment later; in Numba's own code it is raised."""
    from solver.cli import main

    site = "/venv/lib/python3.11/site-packages"
    ours = _Frame(main.__file__)
    callback = _Frame(f"{site}/llvmlite/binding/executionengine.py", "_raw_object_cache_notify")
    made = _Frame(f"{site}/llvmlite/binding/ffi.py", "__init__", _Frame(f"{site}/numba/x.py"))
    for frame in (callback, made, _Frame("/somewhere/else.py", "inner", callback)):
        try:
            main._on_signal(signal.SIGINT, frame)
        except KeyboardInterrupt:  # pytest would take it for the user's
            pytest.fail(f"raised inside llvmlite ({frame.f_code.co_name})")
    assert in_command == [signal.SIGINT] * 3 and main._state.received is None
    with pytest.raises(KeyboardInterrupt):
        main._on_signal(signal.SIGINT, _Frame(f"{site}/numba/core/compiler.py", "compile", ours))
    assert main._state.received == signal.SIGINT


def test_a_signal_delivered_later_arrives():
    from solver.cli import main

    got: list[int] = []
    previous = signal.signal(signal.SIGUSR1, lambda signum, frame: got.append(signum))
    try:
        main._deliver_later(signal.SIGUSR1, 0.01)
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            time.sleep(0.005)
    finally:
        signal.signal(signal.SIGUSR1, previous)
    assert got == [signal.SIGUSR1]


def test_installing_the_handlers_off_the_main_thread_does_nothing():
    # Only the main thread may install signal handlers: elsewhere install_signal_handlers says
    # False and leaves the handlers as they were (it raised ValueError, restoring a handler it
    # had never replaced).
    import threading

    from solver.cli import main

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    result = []
    worker = threading.Thread(target=lambda: result.append(main.install_signal_handlers()))
    worker.start()
    worker.join()
    assert result == [False]
    assert {s: signal.getsignal(s) for s in before} == before
