"""One clip, one constraint set, one output: the work behind `defmove apply` and each batch job.

Everything is read and solved before anything is written, and every write is atomic, so a
failure leaves no partial output and never touches an existing one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from solver.binding import bind_constraint_set
from solver.bvh import format_bvh, read_bvh
from solver.constraint_model import ConstraintSet
from solver.constraint_set import load_constraint_set
from solver.edit import EditResult, edit_clip
from solver.fileio import atomic_write_text
from solver.report import dump_report, edit_report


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


def apply_set(
    clip_path: str | Path,
    cset: ConstraintSet,
    output: str | Path,
    report: str | Path | None = None,
    clip_units: str | None = None,
    set_path: str | None = None,
) -> ApplySummary:
    """Read `clip_path`, apply `cset`, write the edited clip (and the report) atomically."""
    clip = read_bvh(clip_path)
    bound = bind_constraint_set(cset, clip, clip_units=units_override(clip_units), path=set_path)
    result: EditResult = edit_clip(clip, bound)
    text = format_bvh(result.clip)
    report_text = None
    if report is not None:
        report_text = dump_report(edit_report(clip, bound, result.errors, result.solve_seconds))
    atomic_write_text(output, text)
    if report_text is not None:
        atomic_write_text(report, report_text)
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
