"""Atomic writes (solver.files.atomic): several files all or none, and names near the limit.

Both ways of writing are tested: an unnamed file (Linux's O_TMPFILE) and a named temporary
file (elsewhere, or on a file system without O_TMPFILE)."""

from __future__ import annotations

from pathlib import Path

import pytest

import solver.files.atomic as atomic


@pytest.fixture(params=["unnamed", "named"])
def way(request, monkeypatch):
    if request.param == "named":
        monkeypatch.setattr(atomic, "_open_unnamed", lambda folder: None)
    return request.param


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_several_files_are_written_together(tmp_path: Path, way):
    a, b = tmp_path / "a.bvh", tmp_path / "a.report.json"
    a.write_bytes(b"old a")
    atomic.atomic_write_files([(a, [b"new ", b"a"]), (b, [b"new b"])])
    assert a.read_bytes() == b"new a" and b.read_bytes() == b"new b"
    assert leftovers(tmp_path) == []


def test_a_file_that_cannot_be_written_leaves_the_others_as_they_were(tmp_path: Path, way):
    # The report's folder is gone by the time it is written (a read-only folder or a full disk
    # fail the same step): the clip written before it must not have replaced its old output.
    a, b = tmp_path / "a.bvh", tmp_path / "gone" / "a.report.json"
    a.write_bytes(b"old a")
    fresh = tmp_path / "fresh.bvh"
    with pytest.raises(FileNotFoundError) as caught:
        atomic.atomic_write_files([(a, [b"new a"]), (fresh, [b"new"]), (b, [b"new b"])])
    assert caught.value.filename == str(b)  # the error names the file it was writing
    assert a.read_bytes() == b"old a" and not fresh.exists()
    assert leftovers(tmp_path) == []


def test_an_exception_from_the_chunks_leaves_every_target_as_it_was(tmp_path: Path, way):
    a, b = tmp_path / "a.bvh", tmp_path / "b.bvh"
    a.write_bytes(b"old a")
    b.write_bytes(b"old b")

    def failing():
        yield b"half"
        raise ValueError("the writer refused a value")

    with pytest.raises(ValueError):
        atomic.atomic_write_files([(a, [b"new a"]), (b, failing())])
    assert a.read_bytes() == b"old a" and b.read_bytes() == b"old b"
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("length", [240, 246, atomic.NAME_MAX])
def test_a_file_whose_name_is_near_the_limit_can_be_replaced(tmp_path: Path, way, length: int):
    # The temporary name beside it used to be the name plus 14 bytes: past 241 bytes the
    # replacement of an existing file failed with "File name too long".
    target = tmp_path / ("a" * (length - 4) + ".bvh")
    atomic.atomic_write_bytes(target, b"first")
    atomic.atomic_write_bytes(target, b"second")
    assert target.read_bytes() == b"second"
    assert leftovers(tmp_path) == []


def test_a_temporary_prefix_is_cut_at_a_character():
    name = "é" * 200  # 400 bytes in UTF-8
    prefix = atomic._temporary_prefix(name, 12)
    encoded = prefix.encode("utf-8")
    assert len(encoded) + 12 <= atomic.NAME_MAX
    assert prefix.startswith(".é") and prefix.endswith(".") and "\udcc3" not in prefix


def test_a_symlink_is_written_through(tmp_path: Path, way):
    real = tmp_path / "real.bvh"
    real.write_bytes(b"old")
    link = tmp_path / "link.bvh"
    link.symlink_to(real.name)
    atomic.atomic_write_bytes(link, b"new")
    assert link.is_symlink() and real.read_bytes() == b"new"
    assert leftovers(tmp_path) == []


def _link_elsewhere(tmp_path: Path) -> tuple[Path, Path]:
    """(real, link): a file "old" in a folder of its own, and a link to it in `tmp_path`."""
    real = tmp_path / "elsewhere" / "real.bvh"
    real.parent.mkdir()
    real.write_bytes(b"old")
    link = tmp_path / "link.bvh"
    link.symlink_to(real)
    return real, link


def test_an_error_through_a_symlink_names_the_link(tmp_path: Path, way, monkeypatch):
    # The user typed the link's name: an error while writing must say that name, not the
    # target the link resolves to (which the user may never have seen).
    real, link = _link_elsewhere(tmp_path)

    def no_space(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic, "_write_all", no_space)
    monkeypatch.setattr(atomic.os, "fsync", no_space)  # the named way fails at its flush
    with pytest.raises(OSError) as caught:
        atomic.atomic_write_bytes(link, b"new")
    assert caught.value.filename == str(link)
    assert link.is_symlink() and real.read_bytes() == b"old"
    assert leftovers(real.parent) == [] and leftovers(tmp_path) == []


def test_a_failed_rename_through_a_symlink_names_the_link(tmp_path: Path, way, monkeypatch):
    real, link = _link_elsewhere(tmp_path)

    def refused(src, dst, **kwargs):
        raise PermissionError(13, "Permission denied", dst)

    monkeypatch.setattr(atomic.os, "replace", refused)
    with pytest.raises(OSError) as caught:
        atomic.atomic_write_bytes(link, b"new")
    assert caught.value.filename == str(link)
    assert real.read_bytes() == b"old"
