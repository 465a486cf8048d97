"""`defmove batch --cluster local[:N]` and `--scheduler tcp://HOST:PORT` (issue 12, part 2):
batch on Dask's distributed scheduler gives what the local batch gives, byte for byte, with the
same per-clip failures and exit status; a worker killed mid-batch costs no clip; a signal stops
it like the local batch; without Dask it says how to install it.

Every cluster is on 127.0.0.1 and stopped by the test that started it, within bounded time. The
clips are shared clips cut to a few dozen frames (a short solve each) in tmp_path.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from solver.files.bvh import read_bvh
from tests.conftest import SHARED_BVH
from tests.solver.processes import group_members, proc_file, process_stats, run_python

needs_dask = pytest.mark.skipif(  # found, not imported: the batch's processes import it
    importlib.util.find_spec("distributed") is None,
    reason='Dask is the cluster extra: pip install "defmove[cluster]"',
)

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]
DEMO_CLIP = REPO / "resources" / "demo_dance.bvh"  # 592 frames, the set solves 180 of them
DEMO_SET = REPO / "resources" / "demo_constraints.json"
SHARED_CLIPS = (  # three skeletons, CRLF and LF, cm and inches
    "cmu_jumping_jacks_30fps.bvh",
    "bandai_walk_normal_001.bvh",
    "mocapbank_19joints_crlf.bvh",
)
FRAMES = 40
TIMEOUT = 120  # s: any one command


# ------------------------------------------------------------------------------ helpers
def cut_clip(src: Path, dst: Path, frames: int) -> Path:
    """`src` with only its first `frames` motion rows (line endings kept)."""
    data = src.read_bytes()
    m = re.search(rb"Frames:[ \t]*(\d+)", data)
    assert m, src
    eol = b"\r\n" if b"\r\n" in data else b"\n"
    rest = data[m.end() :].split(eol)  # [rest of the Frames line, Frame Time line, rows...]
    rows = [row for row in rest[2:] if row.strip()][:frames]
    head = data[: m.start()] + b"Frames: %d" % len(rows)
    dst.write_bytes(eol.join([head + rest[0], rest[1], *rows]) + eol)
    return dst


def run(*args: object, timeout: float = TIMEOUT, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / "defmove"), *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        timeout=timeout,
        **kw,
    )


def failures(stderr: str) -> list[str]:
    return sorted(line for line in stderr.splitlines() if line.startswith("defmove: failed: "))


def outputs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def without_timing(report: bytes) -> dict:
    doc = json.loads(report)
    doc.pop("solve_seconds")  # the one field that is not the edit's own
    return doc


def assert_same_outputs(got: Path, expected: Path) -> None:
    """The same files; the clips byte-identical, the reports equal but for the solve time."""
    a, b = outputs(got), outputs(expected)
    assert sorted(a) == sorted(b)  # no temporary file, nothing missing
    for name, data in b.items():
        if name.endswith(".report.json"):
            assert without_timing(a[name]) == without_timing(data), name
        else:
            assert a[name] == data, name


def wait_group_gone(pgid: int, timeout: float = 10) -> list[int]:
    end = time.monotonic() + timeout
    while (left := group_members(pgid)) and time.monotonic() < end:
        time.sleep(0.05)
    return left


def stop_group(proc: subprocess.Popen) -> None:
    """End a process started in a session of its own, and its group: SIGTERM, then SIGKILL."""
    for signum, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signum)
        if not wait_group_gone(proc.pid, wait):
            break
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(5)


def start(log: Path, *args: object) -> subprocess.Popen:
    """`args` in a session of its own, its output to the file `log`."""
    with log.open("wb") as out:
        return subprocess.Popen(
            [*map(str, args)], stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )


def worker_processes(parent: int) -> list[int]:
    """The LocalCluster's worker processes: `parent`'s children started by multiprocessing's
    spawn (not its resource tracker)."""
    return [
        pid
        for pid, fields in process_stats()
        if int(fields[1]) == parent and b"spawn_main" in proc_file(pid, "cmdline")
    ]


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> list[Path]:
    """Three shared clips cut short, and a malformed one (cut off inside its hierarchy)."""
    folder = tmp_path_factory.mktemp("clips")
    good = [cut_clip(SHARED_BVH / name, folder / name, FRAMES) for name in SHARED_CLIPS]
    broken = folder / "broken.bvh"
    broken.write_bytes((SHARED_BVH / SHARED_CLIPS[0]).read_bytes()[:2000])
    return [*good[:2], broken, good[2]]


BATCH_OPTIONS = ("--reports", "--plant-feet")


@pytest.fixture(scope="module")
def local_batch(clips, tmp_path_factory) -> tuple[subprocess.CompletedProcess, Path]:
    """The local batch (processes) on `clips`: what the cluster must give."""
    out_dir = tmp_path_factory.mktemp("local") / "out"
    done = run("batch", DEMO_SET, *clips, "-o", out_dir, *BATCH_OPTIONS, "--jobs", "2")
    assert done.returncode == 2, done.stderr  # the malformed clip
    assert "3 of 4 clips written" in done.stderr, done.stderr
    return done, out_dir


def warnings_said(stderr: str) -> list[str]:
    """The warnings about the clips and the set on batch's stderr (every "defmove: " line but
    the failures and a scheduler's notice that it has no workers yet), sorted."""
    return sorted(
        line
        for line in stderr.splitlines()
        if line.startswith("defmove: ")
        and not line.startswith("defmove: failed: ")
        and not line.startswith("defmove: the scheduler ")
    )


def assert_like_local_batch(done: subprocess.CompletedProcess, out_dir: Path, local_batch):
    expected, expected_dir = local_batch
    assert done.returncode == expected.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert failures(done.stderr) == failures(expected.stderr), done.stderr
    # The workers' warnings, said by batch as the local batch says them (the CMU clip's far
    # targets): a worker's own stderr is not batch's, on another machine not even this one's.
    assert warnings_said(expected.stderr), expected.stderr
    assert warnings_said(done.stderr) == warnings_said(expected.stderr), done.stderr
    assert "broken.bvh" in failures(done.stderr)[0]
    assert "3 of 4 clips written" in done.stderr, done.stderr
    assert done.stderr.count(" ok\n") == 3 and done.stderr.count(" FAILED\n") == 1, done.stderr
    assert_same_outputs(out_dir, expected_dir)
    reports = [p for p in out_dir.iterdir() if p.name.endswith(".report.json")]
    assert reports and all("foot_drift" in json.loads(p.read_text()) for p in reports)


# ------------------------------------------------------------------------------ tests
@needs_dask
def test_a_local_cluster_of_two_workers_gives_the_local_batch_byte_for_byte(
    clips, local_batch, tmp_path: Path
):
    """Identical clips and reports (but the solve time), the malformed clip reported and the
    rest written, the same failure line and exit status."""
    out_dir = tmp_path / "out"
    done = run("batch", DEMO_SET, *clips, "-o", out_dir, *BATCH_OPTIONS, "--cluster", "local:2")
    assert_like_local_batch(done, out_dir, local_batch)


@needs_dask
def test_a_goal_in_its_effectors_own_frame_is_said_once_per_batch_on_a_cluster(
    clips, tmp_path: Path
):
    """The set's own-frame goal said once, naming the set, as the local batch says it; the
    clips' own warnings once per clip."""
    doc = json.loads(DEMO_SET.read_text(encoding="utf-8"))
    doc["constraints"][2]["goals"][0]["frame"] = "l_elbow"
    own = tmp_path / "own.json"
    own.write_text(json.dumps(doc), encoding="utf-8")
    good = [clips[0], clips[1], clips[3]]
    local = run("batch", own, *good, "-o", tmp_path / "local", "--jobs", "2")
    done = run("batch", own, *good, "-o", tmp_path / "cluster", "--cluster", "local:2")
    assert local.returncode == done.returncode == 0, (local.stderr, done.stderr)
    said = warnings_said(done.stderr)
    assert said == warnings_said(local.stderr), (done.stderr, local.stderr)
    assert [line for line in said if "own frame" in line] == [
        f"defmove: {own}: constraints[2].goals[0]: the goal is in the effector's own frame "
        "('l_elbow'), so it moves with the effector and can never be met; give \"world\" or "
        'another joint as its "frame"'
    ], done.stderr
    of_clips = [line for line in said if "own frame" not in line]  # the CMU clip's far targets
    assert of_clips and all(line.startswith(f"defmove: {clips[0]}: ") for line in of_clips), said


def miscounted_clip(folder: Path) -> Path:
    """A shared clip cut short whose `Frames:` line says 5 more frames than it has rows: the
    reader warns of it, and reads the rows."""
    clip = cut_clip(SHARED_BVH / SHARED_CLIPS[0], folder / "miscounted.bvh", FRAMES)
    data = clip.read_bytes()
    clip.write_bytes(data.replace(b"Frames: %d" % FRAMES, b"Frames: %d" % (FRAMES + 5), 1))
    return clip


@needs_dask
def test_a_clip_files_reading_warning_comes_back_from_a_cluster_worker(tmp_path: Path):
    """The reader's warning (a `Frames:` count that disagrees with the rows), which a worker
    logs while it reads the clip, is said by batch once, with "defmove: " and the clip's name,
    where the local batch says it: before the clip's other warnings and its progress line. The
    worker's own stderr (here the command's) does not say it as well."""
    clip = miscounted_clip(tmp_path)
    local = run("batch", DEMO_SET, clip, "-o", tmp_path / "local", "--jobs", "1")
    done = run("batch", DEMO_SET, clip, "-o", tmp_path / "cluster", "--cluster", "local:1")
    assert local.returncode == done.returncode == 0, (local.stderr, done.stderr)
    line = f"defmove: {clip}: Frames: says {FRAMES + 5} but {FRAMES} rows were read"
    assert local.stderr.splitlines().count(line) == 1, local.stderr
    assert done.stderr.count("Frames: says") == 1, done.stderr
    assert line in done.stderr.splitlines(), done.stderr
    # The same lines in the same order, but the summary's folder.
    *said, summary = done.stderr.splitlines()
    assert said == local.stderr.splitlines()[:-1], (done.stderr, local.stderr)
    assert summary == f"1 of 1 clips written to {tmp_path / 'cluster'}", done.stderr


# Runs batch on a cluster with the set file replaced once batch has read it, just before the
# cluster starts (an editor saving it, another job rewriting it).
_SET_REPLACED_SCRIPT = """
import sys
from pathlib import Path
import solver.cli.cluster as cluster
from solver.cli.main import main

real_run = cluster.run_on_cluster
def replaced_then_run(*args):
    Path(sys.argv[1]).write_text("{ not a set any more")
    return real_run(*args)
cluster.run_on_cluster = replaced_then_run
sys.exit(main(sys.argv[2:]))
"""


@needs_dask
def test_a_cluster_edits_every_clip_with_the_set_batch_read_once(clips, tmp_path: Path):
    """docs/cli.md: the set's text batch read and checked is what every Dask worker edits
    with; the file replaced meanwhile changes no clip's edit."""
    the_set = tmp_path / "set.json"
    the_set.write_bytes(DEMO_SET.read_bytes())
    good = [clips[0], clips[3]]
    out_dir = tmp_path / "out"
    batch = ["batch", the_set, *good, "-o", out_dir, "--cluster", "local:1"]
    done = run_python(_SET_REPLACED_SCRIPT, the_set, *batch, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert the_set.read_text() == "{ not a set any more"  # the replacement did happen
    expected = tmp_path / "expected"
    assert run("batch", DEMO_SET, *good, "-o", expected, "--jobs", "1").returncode == 0
    assert_same_outputs(out_dir, expected)


_SCHEDULER_WITHOUT_DEFMOVE = """
import sys
sys.modules["solver"] = None  # `import solver…` fails here
from distributed.cli.dask_scheduler import main
main()
"""


@needs_dask
def test_scheduler_runs_on_an_existing_cluster(clips, local_batch, tmp_path: Path):
    """`dask scheduler` and `dask worker` as the README starts them (on 127.0.0.1), then
    `--scheduler tcp://127.0.0.1:PORT`: the same as the local batch. The scheduler runs where
    DefMove cannot be imported: it needs Dask only."""
    address_file = tmp_path / "scheduler.json"
    scheduler = start(
        tmp_path / "scheduler.log",
        sys.executable, "-c", _SCHEDULER_WITHOUT_DEFMOVE,
        "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", address_file,
    )  # fmt: skip
    worker = None
    try:
        end = time.monotonic() + 60
        while not address_file.exists() and time.monotonic() < end:
            assert scheduler.poll() is None, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.1)
        address = json.loads(address_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:"), address
        worker = start(
            tmp_path / "worker.log",
            BIN / "dask", "worker", address, "--nworkers", "1", "--nthreads", "1",
            "--host", "127.0.0.1", "--no-dashboard",
        )  # fmt: skip
        out_dir = tmp_path / "out"
        done = run("batch", DEMO_SET, *clips, "-o", out_dir, *BATCH_OPTIONS, "--scheduler", address)
        assert_like_local_batch(done, out_dir, local_batch)
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                stop_group(proc)
    assert not group_members(scheduler.pid) and not (worker and group_members(worker.pid))


@needs_dask
def test_a_worker_killed_mid_batch_costs_no_clip(tmp_path: Path):
    """SIGKILL to one of two workers while both solve: its clip goes to the other worker (or to
    the one the cluster starts instead); every output written once, whole, as `apply` writes it.
    """
    reference = tmp_path / "reference.bvh"
    assert run("apply", DEMO_CLIP, DEMO_SET, "-o", reference).returncode == 0
    folder = tmp_path / "clips"
    folder.mkdir()
    names = [f"clip{i}.bvh" for i in range(4)]
    for name in names:
        (folder / name).write_bytes(DEMO_CLIP.read_bytes())
    out_dir = tmp_path / "out"
    proc = subprocess.Popen(
        [BIN / "defmove", "batch", DEMO_SET, *(folder / n for n in names), "-o", out_dir,
         "--cluster", "local:2"],
        stderr=subprocess.PIPE,
        start_new_session=True,
    )  # fmt: skip
    try:
        first = proc.stderr.readline().decode()  # one clip written: both workers are busy
        assert " ok" in first, first
        workers = worker_processes(proc.pid)
        assert len(workers) == 2, workers
        os.kill(workers[0], signal.SIGKILL)
        rest = proc.stderr.read().decode()
        code = proc.wait(TIMEOUT)
    finally:
        stop_group(proc)
        proc.stderr.close()
    stderr = first + rest
    assert code == 0, stderr
    assert "4 of 4 clips written" in stderr and "Traceback" not in stderr, stderr
    assert sorted(os.listdir(out_dir)) == names, stderr  # no temporary file
    for name in names:
        assert (out_dir / name).read_bytes() == reference.read_bytes(), name


@needs_dask
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_cancels_the_cluster_and_writes_nothing_partial(
    tmp_path: Path, signum: int, status: int
):
    """Ctrl-C / SIGTERM once a clip is written: 130 / 143 within seconds, batch's summary of
    what was written, the LocalCluster closed (no process of the group left), only whole
    outputs in the folder."""
    folder = tmp_path / "clips"
    folder.mkdir()
    clips = [folder / f"clip{i}.bvh" for i in range(4)]
    for clip in clips:
        clip.write_bytes(DEMO_CLIP.read_bytes())
    out_dir = tmp_path / "out"
    proc = subprocess.Popen(
        [BIN / "defmove", "batch", DEMO_SET, *clips, "-o", out_dir, "--cluster", "local:1"],
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        first = proc.stderr.readline().decode()
        assert " ok" in first, first
        sent = time.monotonic()
        proc.send_signal(signum)
        rest = proc.stderr.read().decode()
        code = proc.wait(TIMEOUT)
        took = time.monotonic() - sent
        left = wait_group_gone(proc.pid, 10)
    finally:
        stop_group(proc)
        proc.stderr.close()
    stderr = first + rest
    assert code == status, stderr
    assert took < 10, f"{took:.1f} s to stop"
    assert not left, left
    lines = stderr.splitlines()
    assert "defmove: interrupted" in lines and "Traceback" not in stderr, stderr
    summary = next(line for line in lines if " clips written to " in line)
    written = summary.partition(": ")[2].split(", ")
    assert int(summary.split()[0]) == len(written) >= 1, summary
    assert sorted(os.listdir(out_dir)) == sorted(written), stderr  # nothing partial
    for name in written:  # whole: every frame of the clip is there
        assert read_bvh(out_dir / name).n_frames == read_bvh(DEMO_CLIP).n_frames, name


_WITHOUT_DASK = """
import sys
sys.modules["dask"] = sys.modules["distributed"] = None  # `import distributed` fails
import solver, solver.cli.main, solver.cli.commands, solver.cli.cluster, solver.cli.pipeline
from solver.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("where", [("--cluster", "local:2"), ("--scheduler", "tcp://127.0.0.1:1")])
def test_without_dask_it_says_how_to_install_it(tmp_path: Path, where: tuple[str, str]):
    clip = cut_clip(SHARED_BVH / SHARED_CLIPS[0], tmp_path / "clip.bvh", 10)
    out_dir = tmp_path / "out"
    done = run_python(
        _WITHOUT_DASK, "batch", DEMO_SET, clip, "-o", out_dir, *where, timeout=TIMEOUT
    )
    assert done.returncode == 2, done.stderr
    assert 'pip install "defmove[cluster]"' in done.stderr, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert not out_dir.exists()  # refused before anything is read or made


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        (["--cluster", "local:0"], "N >= 1"),
        (["--cluster", "remote"], "local or local:N"),
        (["--scheduler", "nohost"], "tcp://HOST:PORT"),
        (["--cluster", "local:1", "--scheduler", "tcp://127.0.0.1:1"], "not allowed with"),
        (["--cluster", "local:1", "--jobs", "2"], "--jobs"),
    ],
)
def test_cluster_options_are_refused_before_anything_is_read(
    tmp_path: Path, options: list[str], needle: str
):
    out_dir = tmp_path / "out"
    done = run("batch", DEMO_SET, DEMO_CLIP, "-o", out_dir, *options)
    assert done.returncode == 2, done.stderr
    assert needle in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not out_dir.exists()


_EVERY_MODULE_WITHOUT_DASK = """
import importlib, pkgutil, sys
sys.modules["dask"] = sys.modules["distributed"] = None
import solver, solver.cli.main
names = [m.name for m in pkgutil.walk_packages(solver.__path__, "solver.")
         if not m.name.endswith(".__main__")]  # (those run the command)
for name in names:
    importlib.import_module(name)
solver.cli.main._parser().parse_args(["batch", "s.json", "c.bvh", "-o", "o", "--cluster", "local"])
print(len(names))
"""


def test_every_solver_module_imports_without_dask():
    done = run_python(_EVERY_MODULE_WITHOUT_DASK, timeout=TIMEOUT)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout) > 40, done.stdout


def test_a_cluster_worker_parses_the_set_once_for_all_its_tasks(monkeypatch, tmp_path: Path):
    """Each task brings the set's bytes (the scheduler needs no DefMove); a worker parses them
    once (`worker_set`), and every task's edit is the same. The tasks run here as a worker runs
    them: `cluster_job` called, no Dask needed."""
    import solver.sets.io as io
    from solver.cli.cluster import cluster_job

    parses: list[str | None] = []
    real = io.parse_constraint_set

    def counted(text: str, path: str | None = None):
        parses.append(path)
        return real(text, path)

    monkeypatch.setattr(io, "parse_constraint_set", counted)
    the_set = tmp_path / "set.json"  # a name of its own: no other test's parse to reuse
    the_set.write_bytes(DEMO_SET.read_bytes())
    clip = cut_clip(SHARED_BVH / SHARED_CLIPS[0], tmp_path / "a.bvh", FRAMES)
    task = (clip.read_bytes(), str(clip), the_set.read_bytes(), str(the_set), "o.bvh", None)
    done = [cluster_job(*task, "auto", "auto", None) for _ in range(3)]
    assert parses == [str(the_set)]
    assert done[0][0] == "ok" and done[1] == done[0] and done[2] == done[0]


def test_a_cluster_task_takes_its_readers_warning_and_leaves_the_logger_as_it_was(
    caplog, tmp_path: Path
):
    """`cluster_job` run here as a worker runs it: the reader's warning is the first of the
    task's warnings, said as logged, and is not logged in the process (a worker's stderr);
    outside a task the reader logs it as before."""
    import logging

    from solver.cli.cluster import cluster_job

    log = logging.getLogger("solver")
    before = (log.propagate, list(log.handlers))
    clip = miscounted_clip(tmp_path)
    text = f"{clip}: Frames: says {FRAMES + 5} but {FRAMES} rows were read"
    task = (clip.read_bytes(), str(clip), DEMO_SET.read_bytes(), str(DEMO_SET), "o.bvh", None)
    with caplog.at_level(logging.WARNING):
        status, _, said = cluster_job(*task, "auto", "auto", None)
        assert status == "ok" and said[0] == (None, text, False), said
        assert [line for _, line, _ in said].count(text) == 1, said
        assert not any("Frames: says" in r.getMessage() for r in caplog.records), caplog.text
        assert (log.propagate, list(log.handlers)) == before
        read_bvh(clip)
    assert [r.getMessage() for r in caplog.records] == [text]
