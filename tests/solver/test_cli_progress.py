"""`defmove apply`'s progress on stderr: a bar redrawn in place when stderr is a terminal (a real
pty here), nothing when it is not (logs, pipes, tests' captured output), plain lines with
`--progress`, none on a terminal with `--no-progress`. The bar is batch's `ProgressBar`."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

from solver.cli.commands import BatchWarnings, PhaseProgress, ProgressBar

REPO = Path(__file__).resolve().parents[2]
CLIP = REPO / "resources" / "demo_dance.bvh"
SET = REPO / "resources" / "demo_reach.json"
BAR = "\r\x1b[2K["

pty = pytest.importorskip("pty")


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    return env


def _apply(tmp_path: Path, *options: str, terminal: bool) -> tuple[int, str]:
    """`defmove apply` on the demo clip in a real process; (status, what reached stderr), with
    stderr a pty when `terminal`."""
    cmd = [sys.executable, "-m", "solver.cli", "apply", str(CLIP), str(SET)]
    cmd += ["-o", str(tmp_path / "out.bvh"), *options]
    if not terminal:
        done = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=300)
        return done.returncode, done.stderr
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=slave, env=_env()
    )
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the pty
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(timeout=300), b"".join(chunks).decode()


def test_apply_on_a_terminal_draws_a_bar_for_the_solve_and_the_writing(tmp_path):
    status, err = _apply(tmp_path, terminal=True)
    assert status == 0, err
    assert BAR in err
    assert "frames solved" in err and "rows written" in err
    # Each phase ends its line full, before the summary.
    assert "rows written\r\nwrote " in err
    last = err.split("rows written")[-2].rsplit("[", 1)[1]
    assert last.startswith("#" * 30 + "] ")


def test_apply_says_nothing_more_when_stderr_is_not_a_terminal(tmp_path):
    status, err = _apply(tmp_path, terminal=False)
    assert status == 0, err
    assert err.startswith("wrote ") and err.count("\n") == 1
    assert "[" not in err and "\r" not in err and "\x1b" not in err


def test_apply_progress_forced_into_a_pipe_is_plain_lines(tmp_path):
    status, err = _apply(tmp_path, "--progress", terminal=False)
    assert status == 0, err
    lines = err.splitlines()
    assert "\r" not in err and "\x1b" not in err
    assert any(line.endswith("frames solved") and "] " in line for line in lines)
    assert lines[-2].startswith("[" + "#" * 30 + "] ") and lines[-2].endswith("rows written")
    assert lines[-1].startswith("wrote ")


def test_no_progress_on_a_terminal(tmp_path):
    status, err = _apply(tmp_path, "--no-progress", terminal=True)
    assert status == 0, err
    assert BAR not in err and "rows written" not in err
    assert err.startswith("wrote ")


def test_a_bad_input_with_progress_is_the_usual_refusal(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{", encoding="utf-8")
    cmd = [sys.executable, "-m", "solver.cli", "apply", str(CLIP), str(bad), "--progress"]
    cmd += ["-o", str(tmp_path / "out.bvh")]
    done = subprocess.run(cmd, capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 2
    assert done.stderr.startswith("defmove: error: ") and "solved" not in done.stderr
    assert not (tmp_path / "out.bvh").exists()


# ----------------------------------------------------------------------------- in process
class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_phase_bars_are_batch_progress_bars_throttled():
    out = io.StringIO()
    progress = PhaseProgress(out)
    progress("solving", 0, 0)  # nothing to solve: no bar
    for done in range(1, 1001):
        progress("solving", done, 1000)
    progress("writing", 10, 20)
    progress("writing", 20, 20)
    lines = out.getvalue().splitlines()
    # Plain lines: the first, at most one a second, the last of each phase.
    assert lines[0] == "[" + "." * 30 + "] 1/1000 frames solved"
    assert lines[-3] == "[" + "#" * 30 + "] 1000/1000 frames solved"
    assert len(lines) <= 6
    assert lines[-1] == "[" + "#" * 30 + "] 20/20 rows written"
    assert isinstance(progress.bar, ProgressBar)


def test_reading_is_shown_in_mb_and_not_for_a_small_clip():
    term = _Terminal()
    progress = PhaseProgress(term)
    progress("reading", 500_000, 900_000)
    assert term.getvalue() == ""
    progress("reading", 3 << 20, 8 << 20)
    assert term.getvalue().startswith(BAR) and term.getvalue().endswith("3/8 MB read")
    progress.close()  # stopped before the end: the line is ended
    assert term.getvalue().endswith("\n")


def test_batch_bar_unchanged_steps_every_clip():
    out = io.StringIO()
    bar = ProgressBar(3, out)
    for name in "abc":
        bar.step(f"{name}.bvh ok")
    assert out.getvalue().splitlines() == [
        "[" + "#" * 10 + "." * 20 + "] 1/3 a.bvh ok",
        "[" + "#" * 20 + "." * 10 + "] 2/3 b.bvh ok",
        "[" + "#" * 30 + "] 3/3 c.bvh ok",
    ]


def test_batch_says_its_jobs_warnings_above_the_bar_and_the_sets_once():
    term = _Terminal()
    bar = ProgressBar(2, term)
    warnings = BatchWarnings(bar)
    own = ("set.json: constraints[2].goals[0]: the goal is in the effector's own frame", True)
    for name in "ab":
        warnings.say(((f"{name}.bvh", "2 joints: too few to judge units", False), (name, *own)))
        bar.step(f"{name}.bvh ok")
    # On a terminal the bar's line is cleared before a warning and drawn again at the step.
    assert term.getvalue().split("\r\x1b[2K") == [
        "",
        "defmove: a.bvh: 2 joints: too few to judge units\n",
        f"defmove: {own[0]}\n",
        "[" + "#" * 15 + "." * 15 + "] 1/2 a.bvh ok",
        "defmove: b.bvh: 2 joints: too few to judge units\n",
        "[" + "#" * 30 + "] 2/2 b.bvh ok\n",
    ]
