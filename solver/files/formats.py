"""Output formats of a clip, chosen by the file name's extension: `.bvh`, `.glb`, `.gltf`.

`output_format` refuses any other extension (an `InputError`: the command line exits 2) before
anything is read or solved; `encode_clip` gives a format's bytes and `write_clip` writes them
atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

from solver.clip import Clip
from solver.errors import InputError
from solver.files.units import ClipUnits

# Extension -> format name (what `batch --format` takes).
FORMATS = {".bvh": "bvh", ".glb": "glb", ".gltf": "gltf"}
FORMAT_NAMES = tuple(FORMATS.values())


def output_format(path: str | os.PathLike[str]) -> str:
    """ "bvh", "glb" or "gltf" by `path`'s extension (any case); else InputError naming it."""
    suffix = Path(os.fspath(path)).suffix
    fmt = FORMATS.get(suffix.lower())
    if fmt is None:
        said = f"extension {suffix!r}" if suffix else "no extension"
        raise InputError(
            f"unknown output format ({said}): the output must end in .bvh, .glb or .gltf",
            os.fspath(path),
        )
    return fmt


def encode_clip(clip: Clip, path: str | os.PathLike[str], units: ClipUnits | None = None) -> bytes:
    """The bytes of `clip` in `path`'s format. `units` (the clip's unit and up axis, detected
    when None) only matter to glTF, which is in metres and Y up."""
    fmt = output_format(path)
    if fmt == "bvh":
        from solver.files.bvh import format_bvh

        return format_bvh(clip).encode("utf-8")
    from solver.files.gltf import format_gltf_file

    return format_gltf_file(clip, path, units)


def write_clip(clip: Clip, path: str | os.PathLike[str], units: ClipUnits | None = None) -> None:
    """Write `clip` to `path` in the format its extension names, atomically."""
    from solver.files.atomic import atomic_write_bytes

    atomic_write_bytes(path, encode_clip(clip, path, units))
