"""One clip, one constraint set, one output: the work behind `defmove apply` and each batch job.

Everything is read and solved before anything is written, and every write is atomic, so a
failure leaves no partial output and never touches an existing one.
"""

from __future__ import annotations

import functools
import logging
import os
import stat
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from solver.errors import InputError
from solver.files.atomic import NAME_MAX

if TYPE_CHECKING:
    from solver.contacts.cli import PlantOptions
    from solver.sets.model import ConstraintSet

# The solver's modules (numpy, Numba) are imported by the functions that solve, not here: the
# output checks below run in `batch`'s parent, which solves nothing.


@dataclass(frozen=True)
class ApplySummary:
    clip: str
    output: str
    frames: int
    solved_frames: int
    solve_seconds: float
    max_error_per_constraint: dict[str, float]


def units_override(clip_units: str | None) -> str | None:
    """`--clip-units auto` (or `--up auto`) means detect: no override."""
    return None if clip_units in (None, "auto") else clip_units


def _file_id(path: str) -> tuple[int, int] | None:
    """(device, inode) of the file `path` names (through symlinks), None if there is none."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def check_output_paths(
    inputs: Sequence[str | Path | None], outputs: Sequence[str | Path | None]
) -> None:
    """Refuse, before any work, outputs that cannot be written or would replace an input.

    An output must name a file (not a folder) in an existing folder, differ from every input
    (inputs are never modified) and from the other outputs: not the same path, not a symlink to
    one, not a hard link to one (the same device and inode). Raises `InputError` naming it.
    """
    taken: dict[str, str] = {}
    taken_ids: dict[tuple[int, int], str] = {}
    for given in inputs:
        if given is not None and os.fspath(given):
            what = f"the input {os.fspath(given)}"
            taken[os.path.realpath(given)] = what
            file_id = _file_id(os.fspath(given))
            if file_id is not None:
                taken_ids.setdefault(file_id, what)
    for given in outputs:
        if given is None:
            continue
        name = os.fspath(given)
        if not name:
            raise InputError("an output needs a file name", "''")
        target = Path(name)
        if _is_dir(target, name):
            raise InputError("is a folder: an output must be a file", name)
        if _is_special(target):
            raise InputError(
                "is not a regular file (a device, a pipe or a socket): an output is written as "
                "a new file",
                name,
            )
        folder = target.parent
        if not _is_dir(folder, name):
            what = "is not a folder" if _exists(folder, name) else "does not exist"
            raise InputError(f"cannot write here: the folder {os.fspath(folder)!r} {what}", name)
        real = os.path.realpath(target)
        if real in taken:
            raise InputError(f"the output would overwrite {taken[real]}", name)
        file_id = _file_id(name)
        if file_id is not None and file_id in taken_ids:
            raise InputError(
                f"the output is a hard link to {taken_ids[file_id]} (the same file under "
                "another name)",
                name,
            )
        taken[real] = f"the output {name}"
        if file_id is not None:
            taken_ids[file_id] = f"the output {name}"


def _is_dir(path: Path, name: str) -> bool:
    """`path.is_dir()`, an OS refusal of the path itself (a name too long) an `InputError`
    naming the output `name`."""
    return _asked(path.is_dir, name)


def _asked(question: Callable[[], bool], name: str) -> bool:
    try:
        return question()
    except OSError as exc:
        raise InputError(f"cannot write here: {_reason(exc)}", name) from None


def _is_special(path: Path) -> bool:
    """`path` (through symlinks) exists and is neither a file nor a folder."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _exists(path: Path, name: str) -> bool:
    """`path.exists()`, as `_is_dir`."""
    return _asked(path.exists, name)


def _reason(exc: OSError) -> str:
    return (exc.strerror or str(exc)).lower()


def batch_outputs(
    set_path: str, clips: Sequence[str], out_dir: str, reports: bool, fmt: str = "bvh"
) -> list[tuple[str, str | None]]:
    """The (clip, report) outputs of `batch` in `out_dir`, checked before any work: refused
    (`InputError`) when two outputs would have one name (two clips of one name, a.bvh's and
    a.BVH's reports), `out_dir` is a file or the folder of an input
    clip (once, naming the folder and the clips), or an output would replace an input or be a
    hard link to one. `fmt` "glb" or "gltf" names each output after its clip with that
    extension instead of the clip's own file name ("bvh")."""
    names = [_output_name(Path(c), fmt) for c in clips]
    folder = Path(out_dir)
    if _exists(folder, out_dir) and not _is_dir(folder, out_dir):
        raise InputError("is not a folder: -o names the folder the clips are written to", out_dir)
    outputs = [
        (
            os.fspath(folder / n),
            os.fspath((folder / n).with_suffix(".report.json")) if reports else None,
        )
        for n in names
    ]
    # Two outputs under one name, whether the folder exists yet: two clips of one name (x/a.bvh,
    # y/a.bvh), or a.bvh's and a.BVH's reports
    written: dict[str, str] = {}
    for clip, pair in zip(clips, outputs, strict=True):
        for out in pair:
            if out is None:
                continue
            if out in written:
                raise InputError(
                    f"the clips {written[out]} and {os.fspath(clip)} would both write {out}",
                    out_dir,
                )
            written[out] = os.fspath(clip)
    for out in written:  # refused now, not clip by clip (in a new folder the OS would not say)
        if len(os.fsencode(Path(out).name)) > NAME_MAX:
            raise InputError("cannot write here: file name too long", out)
    if not _is_dir(folder, out_dir):
        return outputs  # created later: nothing in it can be an input
    own = [c for c in clips if _same_folder(Path(c).parent, folder)]
    if own:
        shown = ", ".join(map(os.fspath, own[:3])) + (
            f" and {len(own) - 3} more" if len(own) > 3 else ""
        )
        raise InputError(
            f"is the folder of the input clip{'s' if len(own) > 1 else ''} {shown}: the outputs "
            "would replace the inputs; -o must name another folder",
            out_dir,
        )
    check_output_paths([set_path, *clips], [p for pair in outputs for p in pair])
    return outputs


def _output_name(clip: Path, fmt: str) -> str:
    """The clip's own file name when it already ends in the format's extension (any case),
    else its stem with that extension."""
    return clip.name if clip.suffix.lower() == f".{fmt}" else f"{clip.stem}.{fmt}"


def _same_folder(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


# `progress(phase, done, total)`: "reading" (bytes of motion rows parsed), "solving" (frames
# solved of the frames to solve), then "writing" (rows written of the clip's rows).
Progress = Callable[[str, int, int], None]


def _write(path: str | Path, data: str | bytes) -> None:
    _write_files([(path, [data.encode("utf-8") if isinstance(data, str) else data])])


def _write_files(writes: Sequence[tuple[str | Path, Iterable[bytes]]]) -> None:
    """Write every (path, chunks) atomically, all or none (`atomic_write_files`): an edit's
    output and its report are both written or neither is replaced. An OS error (a read-only
    folder, no space) is an `InputError` naming the file it was writing."""
    from solver.files.atomic import atomic_write_files

    try:
        atomic_write_files(writes)
    except OSError as exc:  # e.g. a read-only folder: the user named a place we cannot write
        name = exc.filename if exc.filename is not None else writes[0][0]
        raise InputError(f"cannot write the file: {exc.strerror or exc}", os.fspath(name)) from None


def _clip_chunks(path: str | Path, clip, units=None, progress: Progress | None = None):
    """The edited clip's bytes in `path`'s format, as chunks: a BVH formatted a chunk of rows
    at a time (written as it is formatted, never held whole); glTF (metres, Y up: `units` the
    clip's unit and up axis) encoded whole, its binary buffer being a few bytes per key."""
    from solver.files.bvh import bvh_file_chunks
    from solver.files.formats import encode_clip, output_format

    if output_format(path) != "bvh":
        return [encode_clip(clip, path, units)]
    rows = None if progress is None else (lambda done, total: progress("writing", done, total))
    return bvh_file_chunks(clip, progress=rows)


def check_readable_values(clip, clip_path=None, set_path=None) -> None:
    """Refuse (`NonFiniteOutputError`, nothing written) an edited clip holding a value beyond
    the ±`MAX_ABS_BVH_NUMBER` the reader accepts: its file could not be read back (a target
    far away, within the set's limits, can drive the root there). Names the first such column
    and the frame of its largest value."""
    import numpy as np

    from solver import limits
    from solver.errors import NonFiniteOutputError

    size = np.abs(clip.channels)
    columns = np.flatnonzero(size.max(axis=0, initial=0.0) > limits.MAX_ABS_BVH_NUMBER)
    if columns.size == 0:
        return
    column = int(columns[0])
    frame = int(np.argmax(size[:, column]))
    sk = clip.skeleton
    joint = int(sk.channel_joint[column])
    name = f"{sk.names[joint]}.{sk.channel_names(joint)[column - sk.columns(joint).start]}"
    value = clip.channels[frame, column]
    raise NonFiniteOutputError.of_solve(
        f"{name} the value {value:.6g}, beyond the ±{limits.MAX_ABS_BVH_NUMBER:g} a BVH file "
        "may hold: nothing written",
        clip_path,
        set_path,
        frame,
    )


@dataclass(frozen=True)
class EditedClip:
    """What one clip's edit gives: the output's bytes, the report's (None without one) and the
    summary; nothing written yet."""

    output: bytes
    report: bytes | None
    summary: ApplySummary


@dataclass(frozen=True)
class EditOptions:
    """What one clip's edit writes and how, the same for `apply_set`, `edit_clip_bytes` and
    `apply_files`: the `output` (its extension gives the format) and the `report` (None: none).

    `clip_units` and `up` override the clip's detected unit and up axis ("auto" or None:
    detect); the up axis decides the height the unit is judged by. `set_path` names the set in
    messages (None: the set's own source; `apply_files` reads the set from it). `plant_feet`:
    the clip's foot contacts are detected (with its thresholds when it is a `PlantOptions`) and
    planted at priority 1 above the set (`solver.contacts`); the report then gains
    `"foot_drift"`."""

    output: str | Path
    report: str | Path | None = None
    clip_units: str | None = None
    set_path: str | None = None
    up: str | None = None
    plant_feet: bool | PlantOptions = False


def apply_set(
    clip_path: str | Path,
    cset: ConstraintSet,
    options: EditOptions,
    progress: Progress | None = None,
) -> ApplySummary:
    """Read `clip_path`, apply `cset`, write the edited clip (and the report) atomically, as
    `options` say. `progress(phase, done, total)`, when given, hears how the solve and the
    writing advance (`Progress`).

    Memory: the clip, the edited clip and the solver's working arrays; a BVH output's text is
    formatted a chunk at a time into the atomic file, never held whole (docs/limits.md). The
    output is byte for byte `edit_clip_bytes`'s (what a cluster's worker returns)."""
    from solver.files.bvh import read_bvh
    from solver.files.formats import output_format

    output, report = options.output, options.report
    check_output_paths([clip_path, options.set_path or cset.source], [output, report])
    output_format(output)  # an unknown extension is refused before anything is read
    reading = None if progress is None else (lambda done, total: progress("reading", done, total))
    clip = read_bvh(clip_path, progress=reading)
    result, report_text, summary = _solve(clip, str(clip_path), cset, options, progress)
    units = _output_units(clip, output, options.clip_units, options.up)
    writes = [(output, _clip_chunks(output, result.clip, units, progress))]
    if report_text is not None:
        writes.append((report, [report_text.encode("utf-8")]))
    _write_files(writes)
    return summary


def write_edited(
    data: bytes, report_data: bytes | None, output: str | Path, report: str | Path | None
) -> None:
    """Write an edit's output's bytes and its report's atomically, both or neither."""
    writes: list[tuple[str | Path, Iterable[bytes]]] = [(output, [data])]
    if report_data is not None and report is not None:
        writes.append((report, [report_data]))
    _write_files(writes)


def edit_clip_bytes(
    data: bytes, clip_name: str, cset: ConstraintSet, options: EditOptions
) -> EditedClip:
    """The edit of one clip, from the bytes of its BVH file to the output's bytes (and the
    report's): each task on a Dask cluster (solver.cli.cluster). Reads and writes no file:
    `clip_name` names the clip in messages, the options' `output` and `report` only give the
    format (by extension) and the glTF's name. The output is `apply_set`'s."""
    from solver.files.bvh import parse_bvh_bytes
    from solver.files.formats import encode_clip

    clip = parse_bvh_bytes(data, clip_name)
    del data  # the caller's copy aside, the bytes are no longer needed
    result, report_text, summary = _solve(clip, clip_name, cset, options, None)
    units = _output_units(clip, options.output, options.clip_units, options.up)
    out = encode_clip(result.clip, options.output, units)
    return EditedClip(out, None if report_text is None else report_text.encode("utf-8"), summary)


def _solve(clip, clip_name: str, cset: ConstraintSet, options: EditOptions, progress):
    """`apply_set`'s and `edit_clip_bytes`'s common part: the plant set if asked, the binding,
    the solve, the checks that nothing unwritable comes out, the report's text (None without
    one) and the summary. Returns (EditResult, report text, ApplySummary)."""
    import numpy as np

    from solver.cli.report import check_finite_result, dump_report, edit_report
    from solver.clip import warnings_if_done
    from solver.ik import kernels
    from solver.ik.edit import edit_clip
    from solver.sets.binding import bind_constraint_set

    detection = None
    # The warnings of the detection and the binding (the units guessed, ...) once the set has
    # bound: a clip the set is refused on gets the refusal alone.
    with warnings_if_done():
        if options.plant_feet:
            from solver.contacts.cli import planted_set

            cset, detection = planted_set(
                cset,
                clip,
                units_override(options.clip_units),
                units_override(options.up),
                options=options.plant_feet,
            )
        bound = bind_constraint_set(
            cset,
            clip,
            clip_units=units_override(options.clip_units),
            path=options.set_path,
            clip_up=units_override(options.up),
        )
    # Load (or on a fresh install, compile) the kernels first: solve_seconds is the solve.
    kernels.warm_up()
    solving = None if progress is None else (lambda done, total: progress("solving", done, total))
    result = edit_clip(clip, bound, progress=solving)
    # Nothing written if not finite (an aim's NaN, no direction on that frame, is let through).
    check_finite_result(result, clip_name, options.set_path or cset.source, bound)
    check_readable_values(result.clip, clip_name, options.set_path or cset.source)
    report_text = None
    if options.report is not None:
        doc = edit_report(
            clip, result.clip, bound, result.errors, result.solve_seconds, units=cset.units
        )
        if detection is not None:
            from solver.contacts.plant import drift_report

            doc["foot_drift"] = drift_report(detection, clip, result.clip)
        report_text = dump_report(doc, options.report)
    maxima = {  # fmax: an aim's NaN frames (no direction) do not count
        c.name: float(np.fmax.reduce(result.errors[:, k], initial=0.0))
        for k, c in enumerate(bound.constraints)
    }
    summary = ApplySummary(
        clip=clip_name,
        output=str(options.output),
        frames=clip.n_frames,
        solved_frames=int(result.solved.sum()),
        solve_seconds=result.solve_seconds,
        max_error_per_constraint=maxima,
    )
    return result, report_text, summary


def load_set(set_path: str | Path):
    """`load_constraint_set`, warning (stderr) about each field that looks like a misspelt known
    one: kept and ignored, it would silently leave the setting meant at its default."""
    return read_set(set_path)[1]


def read_set(set_path: str | Path):
    """(the file's text, the set it holds): `load_set` that also gives the text it read, which
    batch sends to its workers so that every clip is edited with the set it validated (the
    file may be replaced while the batch runs)."""
    from solver.sets.io import misspelt_fields, parse_constraint_set, read_constraint_set_text

    text = read_constraint_set_text(set_path)
    cset = parse_constraint_set(text, os.fspath(set_path))
    for where, known in misspelt_fields(cset):
        logging.getLogger("defmove").warning(
            "%s: %s: unknown field, ignored (did you mean %r?)", set_path, where, known
        )
    return text, cset


@functools.lru_cache(maxsize=1)
def worker_set(text: str, set_path: str) -> ConstraintSet:
    """The set a batch worker edits with: the text batch read and checked once (`read_set`),
    parsed once per worker process, not once per clip (every clip's job brings the same text;
    a large set took as long to parse as a short clip to solve). The set is immutable: every
    clip's edit reads it, none changes it."""
    from solver.sets.io import parse_constraint_set

    return parse_constraint_set(text, set_path)


def apply_files(
    clip_path: str | Path, options: EditOptions, progress: Progress | None = None
) -> ApplySummary:
    """`defmove apply`: `apply_set` with the set read from the file `options.set_path`."""
    from solver.files.formats import output_format

    set_path = options.set_path
    if set_path is None:
        raise ValueError("apply_files reads the set from options.set_path: none given")
    # before anything is read
    check_output_paths([clip_path, set_path], [options.output, options.report])
    output_format(options.output)
    return apply_set(clip_path, load_set(set_path), options, progress)


def _output_units(clip, output, clip_units: str | None, up: str | None):
    """The clip's unit and up axis (detected unless overridden) when `output` is glTF, which is
    in metres and Y up; None for BVH, written in the clip's own units."""
    from solver.files.formats import output_format

    if output_format(output) == "bvh":
        return None
    from solver.files.units import clip_units as detect

    return detect(clip, units_override(clip_units), units_override(up))


def convert_file(
    clip_path: str | Path,
    output: str | Path,
    clip_units: str | None = None,
    up: str | None = None,
) -> tuple[str, int]:
    """`defmove convert`: read `clip_path` and write it unchanged in `output`'s format (by its
    extension), atomically. Returns (format, frames)."""
    from solver.files.bvh import read_bvh
    from solver.files.formats import encode_clip, output_format

    check_output_paths([clip_path], [output])  # before anything is read
    fmt = output_format(output)
    clip = read_bvh(clip_path)
    _write(output, encode_clip(clip, output, _output_units(clip, output, clip_units, up)))
    return fmt, clip.n_frames
