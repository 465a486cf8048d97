"""One clip, one constraint set, one output: the work behind `defmove apply` and each batch job.

Everything is read and solved before anything is written, and every write is atomic, so a
failure leaves no partial output and never touches an existing one.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from solver.cli.report import dump_report, edit_report
from solver.errors import InputError
from solver.files.atomic import atomic_write_text
from solver.files.bvh import format_bvh, read_bvh
from solver.ik import kernels
from solver.ik.edit import EditResult, edit_clip
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set
from solver.sets.model import ConstraintSet


@dataclass(frozen=True)
class ApplySummary:
    clip: str
    output: str
    frames: int
    solved_frames: int
    solve_seconds: float
    max_error_per_constraint: dict[str, float]


def units_override(clip_units: str | None) -> str | None:
    """`--clip-units auto` means detect: no override."""
    return None if clip_units in (None, "auto") else clip_units


def check_output_paths(
    inputs: Sequence[str | Path | None], outputs: Sequence[str | Path | None]
) -> None:
    """Refuse, before any work, outputs that cannot be written or would replace an input.

    An output must name a file (not a folder) in an existing folder, differ from every input
    (inputs are never modified) and from the other outputs. Raises `InputError` naming it.
    """
    taken: dict[str, str] = {}
    for given in inputs:
        if given is not None and os.fspath(given):
            taken[os.path.realpath(given)] = f"the input {os.fspath(given)}"
    for given in outputs:
        if given is None:
            continue
        name = os.fspath(given)
        if not name:
            raise InputError("an output needs a file name", "''")
        target = Path(name)
        if target.is_dir():
            raise InputError("is a folder: an output must be a file", name)
        folder = target.parent
        if not folder.is_dir():
            what = "is not a folder" if folder.exists() else "does not exist"
            raise InputError(f"cannot write here: the folder {os.fspath(folder)!r} {what}", name)
        real = os.path.realpath(target)
        if real in taken:
            raise InputError(f"the output would overwrite {taken[real]}", name)
        taken[real] = f"the output {name}"


def _write(path: str | Path, text: str) -> None:
    try:
        atomic_write_text(path, text)
    except OSError as exc:  # e.g. a read-only folder: the user named a place we cannot write
        raise InputError(f"cannot write the file: {exc.strerror or exc}", os.fspath(path)) from None


def apply_set(
    clip_path: str | Path,
    cset: ConstraintSet,
    output: str | Path,
    report: str | Path | None = None,
    clip_units: str | None = None,
    set_path: str | None = None,
) -> ApplySummary:
    """Read `clip_path`, apply `cset`, write the edited clip (and the report) atomically."""
    check_output_paths([clip_path, set_path or cset.source], [output, report])
    clip = read_bvh(clip_path)
    bound = bind_constraint_set(cset, clip, clip_units=units_override(clip_units), path=set_path)
    # Load (or on a fresh install, compile) the kernels first: solve_seconds is the solve.
    kernels.warm_up()
    result: EditResult = edit_clip(clip, bound)
    text = format_bvh(result.clip)
    report_text = None
    if report is not None:
        report_text = dump_report(
            edit_report(clip, result.clip, bound, result.errors, result.solve_seconds)
        )
    _write(output, text)
    if report_text is not None:
        _write(report, report_text)
    maxima = {
        c.name: float(result.errors[:, k].max(initial=0.0)) for k, c in enumerate(bound.constraints)
    }
    return ApplySummary(
        clip=str(clip_path),
        output=str(output),
        frames=clip.n_frames,
        solved_frames=int(result.solved.sum()),
        solve_seconds=result.solve_seconds,
        max_error_per_constraint=maxima,
    )


def apply_files(
    clip_path: str | Path,
    set_path: str | Path,
    output: str | Path,
    report: str | Path | None = None,
    clip_units: str | None = None,
) -> ApplySummary:
    cset = load_constraint_set(set_path)
    return apply_set(clip_path, cset, output, report, clip_units, set_path=str(set_path))
