"""Output paths that would replace an input are refused before any work (issue 13).

A hard link is the input's file under another name: writing the output there would not touch
the input's own name, but it is the input the user named (same device and inode, as for a
symlink). `batch -o` set to the clips' own folder is refused once, up front, naming the folder
and the clips, not clip by clip after the workers have started.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from solver.cli.pipeline import batch_outputs, check_output_paths
from solver.errors import InputError
from tests.conftest import SHARED_BVH

DEFMOVE = Path(sys.executable).parent / "defmove"
SHORT = SHARED_BVH / "bandai_run_normal_001.bvh"
SET_TEXT = (
    '{"format": "defmove.constraints", "version": 1, "constraints": '
    '[{"name": "hold", "effector": "r_wrist", "priority": 1}]}'
)


def defmove(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(DEFMOVE), *map(str, args)], capture_output=True, text=True, check=False
    )


def assert_refused_up_front(out: subprocess.CompletedProcess, *needles: object) -> None:
    """Exit 2, one error message naming every needle, no traceback, and no sign of work."""
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("defmove: error: "), out.stderr
    for needle in needles:
        assert str(needle) in lines[0], (needle, out.stderr)


def snapshot(folder: Path) -> dict[str, tuple[int, int, bytes]]:
    """Every file below `folder` with its inode, link count and bytes."""
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            st = path.stat()
            out[os.fspath(path.relative_to(folder))] = (st.st_ino, st.st_nlink, path.read_bytes())
    return out


@pytest.fixture
def inputs(tmp_path: Path) -> tuple[Path, Path]:
    clip = tmp_path / "clip.bvh"
    clip.write_bytes(SHORT.read_bytes())
    cset = tmp_path / "set.json"
    cset.write_text(SET_TEXT)
    return clip, cset


# ------------------------------------------------------------------------------ apply
def test_apply_refuses_an_output_hard_linked_to_the_clip(tmp_path: Path, inputs):
    clip, cset = inputs
    link = tmp_path / "out.bvh"
    os.link(clip, link)
    before = snapshot(tmp_path)
    out = defmove("apply", clip, cset, "-o", link)
    assert_refused_up_front(out, link, "hard link", clip)
    assert snapshot(tmp_path) == before


def test_apply_refuses_a_report_hard_linked_to_the_set(tmp_path: Path, inputs):
    clip, cset = inputs
    link = tmp_path / "report.json"
    os.link(cset, link)
    before = snapshot(tmp_path)
    out = defmove("apply", clip, cset, "-o", tmp_path / "out.bvh", "--report", link)
    assert_refused_up_front(out, link, "hard link", cset)
    assert snapshot(tmp_path) == before


def test_apply_refuses_two_outputs_that_are_one_file(tmp_path: Path, inputs):
    clip, cset = inputs
    out_bvh, report = tmp_path / "out.bvh", tmp_path / "report.json"
    out_bvh.write_text("old\n")
    os.link(out_bvh, report)
    before = snapshot(tmp_path)
    out = defmove("apply", clip, cset, "-o", out_bvh, "--report", report)
    assert_refused_up_front(out, report, "hard link", out_bvh)
    assert snapshot(tmp_path) == before


def test_the_check_compares_device_and_inode(tmp_path: Path):
    a = tmp_path / "a.bvh"
    a.write_text("x")
    os.link(a, tmp_path / "b.bvh")
    with pytest.raises(InputError, match="hard link to the input"):
        check_output_paths([a], [tmp_path / "b.bvh"])
    (tmp_path / "c.bvh").write_text("x")  # the same bytes, another file: fine
    check_output_paths([a], [tmp_path / "c.bvh"])


# ------------------------------------------------------------------------------ batch
@pytest.mark.parametrize("spelling", ["plain", "dot", "symlink"])
def test_batch_into_the_clips_own_folder_is_refused_once(tmp_path: Path, spelling: str):
    clips_dir = tmp_path / "clips"
    clips_dir.mkdir()
    clips = []
    for i in range(5):
        clips.append(clips_dir / f"c{i}.bvh")
        clips[-1].write_bytes(SHORT.read_bytes())
    cset = tmp_path / "set.json"
    cset.write_text(SET_TEXT)
    out_dir = {"plain": clips_dir, "dot": clips_dir / ".", "symlink": tmp_path / "alias"}[spelling]
    if spelling == "symlink":
        out_dir.symlink_to(clips_dir)
    before = snapshot(tmp_path)
    out = defmove("batch", cset, *clips, "-o", out_dir)
    assert_refused_up_front(out, out_dir, "folder of the input clips", clips[0], "2 more")
    assert "written" not in out.stderr and " ok" not in out.stderr  # no clip was started
    assert snapshot(tmp_path) == before


def test_batch_refuses_an_existing_output_hard_linked_to_another_input(tmp_path: Path, inputs):
    clip, cset = inputs
    other = tmp_path / "src" / "walk.bvh"
    other.parent.mkdir()
    other.write_bytes(SHORT.read_bytes())
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    os.link(clip, out_dir / "walk.bvh")  # the output of `other` is the first clip's file
    before = snapshot(tmp_path)
    out = defmove("batch", cset, other, clip, "-o", out_dir)
    assert_refused_up_front(out, out_dir / "walk.bvh", "hard link", clip)
    assert snapshot(tmp_path) == before


def test_batch_refuses_a_report_hard_linked_to_the_set(tmp_path: Path, inputs):
    clip, cset = inputs
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    os.link(cset, out_dir / "clip.report.json")
    before = snapshot(tmp_path)
    out = defmove("batch", cset, clip, "-o", out_dir, "--reports")
    assert_refused_up_front(out, out_dir / "clip.report.json", "hard link", cset)
    assert snapshot(tmp_path) == before


def test_batch_output_checks_come_before_reading_the_set(tmp_path: Path, inputs):
    clip, _ = inputs
    broken = tmp_path / "broken.json"
    broken.write_text("{ not json")
    out = defmove("batch", broken, clip, "-o", tmp_path)
    assert_refused_up_front(out, tmp_path, "folder of the input clip", clip)


def test_batch_outputs_in_a_new_folder_need_no_checks(tmp_path: Path, inputs):
    clip, cset = inputs
    outputs = batch_outputs(os.fspath(cset), [os.fspath(clip)], os.fspath(tmp_path / "new"), True)
    assert outputs == [
        (os.fspath(tmp_path / "new" / "clip.bvh"), os.fspath(tmp_path / "new" / "clip.report.json"))
    ]
    assert not (tmp_path / "new").exists()


# ------------------------------------------------------------------------------ names and writes
@pytest.mark.parametrize("command", ["apply", "convert", "batch"])
def test_an_output_name_too_long_is_refused_up_front(tmp_path: Path, inputs, command: str):
    clip, cset = inputs
    long = tmp_path / ("q" * 300 + ".bvh")
    args = {
        "apply": ("apply", clip, cset, "-o", long),
        "convert": ("convert", clip, "-o", long),
        "batch": ("batch", cset, clip, "-o", tmp_path / ("q" * 300)),
    }[command]
    assert_refused_up_front(defmove(*args), "cannot write here: file name too long")


def test_a_report_name_too_long_is_refused_up_front_in_a_new_folder(tmp_path: Path, inputs):
    # The clip's name fits (249 bytes), its report's does not (257): refused before any work,
    # though the folder does not exist yet (the system then reports no such file, not the name).
    clip, cset = inputs
    long_clip = tmp_path / ("q" * 245 + ".bvh")
    long_clip.write_bytes(clip.read_bytes())
    out = defmove("batch", cset, long_clip, "-o", tmp_path / "new", "--reports")
    assert_refused_up_front(out, "cannot write here: file name too long")
    assert not (tmp_path / "new").exists()


def test_batch_refuses_two_reports_of_one_name_in_a_new_folder(tmp_path: Path, inputs):
    # a.bvh and a.BVH have two outputs but one report name, a.report.json: refused whether
    # the output folder exists yet or not (when it did not, one report was lost silently).
    clip, cset = inputs
    for folder, name in (("x", "a.bvh"), ("y", "a.BVH")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / name).write_bytes(clip.read_bytes())
    clips = [tmp_path / "x" / "a.bvh", tmp_path / "y" / "a.BVH"]
    report = tmp_path / "new" / "a.report.json"
    for out_dir in (tmp_path / "new", tmp_path / "existing"):
        if out_dir.name == "existing":
            out_dir.mkdir()
        out = defmove("batch", cset, *clips, "-o", out_dir, "--reports")
        assert_refused_up_front(out, out_dir / "a.report.json", *clips)
        if out_dir.name == "new":
            assert not report.exists()


@pytest.mark.parametrize(
    ("names", "fmt"), [(("a.bvh", "a.bvh"), "bvh"), (("a.bvh", "a.BVH"), "glb")]
)
@pytest.mark.parametrize("folder", ["new", "existing", "a file"])
@pytest.mark.parametrize("reports", [False, True])
def test_batch_refuses_clips_that_share_an_output_name(
    tmp_path: Path, inputs, names, fmt: str, folder: str, reports: bool
):
    # x/a.bvh and y/a.bvh (or a.bvh and a.BVH as .glb) would both write OUTDIR/a.*: refused
    # before any work, naming OUTDIR, in whatever state OUTDIR is. Each output is OUTDIR/NAME,
    # so a name shared is an output path shared, which the check of every output path (reports
    # included) refuses, naming both clips: the separate count of shared names said no more.
    clip, cset = inputs
    clips = []
    for sub, name in zip(("x", "y"), names, strict=True):
        (tmp_path / sub).mkdir()
        clips.append(os.fspath(tmp_path / sub / name))
        Path(clips[-1]).write_bytes(clip.read_bytes())
    out_dir = tmp_path / "out"
    if folder == "existing":
        out_dir.mkdir()
    elif folder == "a file":
        out_dir.write_text("not a folder")
    with pytest.raises(InputError) as refused:
        batch_outputs(os.fspath(cset), clips, os.fspath(out_dir), reports, fmt)
    assert refused.value.path == os.fspath(out_dir), refused.value
    if folder != "a file":  # that is refused as not a folder
        assert f"a.{fmt}" in str(refused.value), refused.value
    assert out_dir.is_dir() == (folder == "existing") and not any(out_dir.glob("*"))


def test_an_apply_whose_report_cannot_be_written_keeps_the_old_output(tmp_path: Path, inputs):
    # The report's folder disappears while the clip is solved (as a full disk or a read-only
    # folder fail the report's write): the command fails naming the report, and the existing
    # output is not replaced by the new clip (both are written, or neither).
    import shutil

    from solver.cli.pipeline import EditOptions, apply_set
    from solver.sets.io import load_constraint_set

    clip, cset = inputs
    output = tmp_path / "out.bvh"
    output.write_bytes(b"the user's earlier output")
    report_folder = tmp_path / "reports"
    report_folder.mkdir()
    report = report_folder / "out.report.json"

    def progress(phase: str, done: int, total: int) -> None:
        if phase == "solving" and report_folder.exists():
            shutil.rmtree(report_folder)

    options = EditOptions(output=output, report=report, set_path=os.fspath(cset))
    with pytest.raises(InputError) as caught:
        apply_set(clip, load_constraint_set(cset), options, progress)
    assert os.fspath(report) in str(caught.value)
    assert "cannot write the file" in str(caught.value)
    assert output.read_bytes() == b"the user's earlier output"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.bvh", "out.bvh", "set.json"]


def test_a_pipe_as_the_output_is_refused_up_front(tmp_path: Path, inputs):
    clip, _ = inputs
    fifo = tmp_path / "out.bvh"
    os.mkfifo(fifo)
    assert_refused_up_front(defmove("convert", clip, "-o", fifo), fifo, "not a regular file")
    assert fifo.exists() and not fifo.is_file()
