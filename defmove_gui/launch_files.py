"""The files `defmove-gui` is started with: a clip and a set in either order (a desktop passes
the selected files as they come, `Exec=defmove-gui %F`), or a constraint set alone (a
double-click on `NAME.defmove.json`).

A set names joints, not a clip, so a lone set is opened on the first clip it fits (every joint
it names is on the clip), looked for in this order:

1. the clip beside it with the same name: `NAME.bvh` for `NAME.defmove.json` or `NAME.json`;
2. the recent clips, newest first;
3. the bundled demo clip.

None fits: the editor starts empty and says so (open a clip, then the set).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from defmove_resources import resource_path
from solver.errors import InputError
from solver.files.bvh import read_bvh
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set
from solver.sets.model import ConstraintSet

SET_SUFFIXES = (".defmove.json", ".json")
DEMO_CLIP = "demo_dance.bvh"


def is_set_file(path: str | None) -> bool:
    return path is not None and path.lower().endswith(".json")


def sort_files(first: str | None, second: str | None) -> tuple[str | None, str | None]:
    """(clip, set) from the two positional arguments whatever their order: a `.json` file is
    the set, anything else the clip."""
    if is_set_file(first) and not is_set_file(second):
        return second, first
    return first, second


def set_stem(path: str | Path) -> str:
    """`walk` for `walk.defmove.json` and for `walk.json`."""
    name = Path(path).name
    for suffix in SET_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return Path(path).stem


def candidate_clips(set_path: str | Path, recent_files: Iterable[str]) -> list[tuple[Path, str]]:
    """The clips a lone set may go on, in the order tried, each with why it is tried."""
    set_path = Path(set_path)
    stem = set_stem(set_path)
    found: list[tuple[Path, str]] = []
    for suffix in (".bvh", ".BVH"):
        beside = set_path.with_name(stem + suffix)
        if beside.is_file():
            found.append((beside, "the clip beside it"))
            break
    for recent in recent_files:
        if recent.lower().endswith(".bvh") and Path(recent).is_file():
            found.append((Path(recent), "the last clip it fits"))
    found.append((resource_path(DEMO_CLIP), "the demo clip"))
    seen: set[Path] = set()
    unique = []
    for path, why in found:
        key = path.resolve()
        if key not in seen:
            seen.add(key)
            unique.append((path, why))
    return unique


def fits(cset: ConstraintSet, clip_path: Path, clip_units: str | None = None) -> bool:
    """Every joint `cset` names is on the clip (it binds), read without telling anyone."""
    try:
        clip = read_bvh(clip_path)
        bind_constraint_set(cset, clip, clip_units=clip_units)
    except (InputError, OSError, UnicodeDecodeError, ValueError):
        return False
    return True


def clip_for_set(
    cset: ConstraintSet,
    set_path: str | Path,
    recent_files: Iterable[str],
    clip_units: str | None = None,
) -> tuple[Path, str] | None:
    """The first candidate clip `cset` fits, with why it was chosen; None when none fits."""
    for path, why in candidate_clips(set_path, recent_files):
        if fits(cset, path, clip_units):
            return path, why
    return None


def open_lone_set(window, set_path: str) -> bool:
    """A set without a clip: open it on the first clip it fits (`launch_files`), or say why
    none was opened."""
    from defmove_gui.file_actions import describe

    try:
        cset = load_constraint_set(set_path)
    except (InputError, OSError, UnicodeDecodeError) as exc:
        window.show_error("Cannot open file", describe(exc))
        return False
    units = window.doc.clip_units_override
    found = clip_for_set(cset, set_path, window.settings.recent_files(), units)
    if found is None:
        window.show_error(
            "No clip for this constraint set",
            f"{set_path}: no clip it fits was found (beside it as {set_stem(set_path)}.bvh, "
            "among the recent clips, or the demo). Open a clip (File ▸ Open clip…), then load "
            "the set onto it (File ▸ Open constraint set…).",
        )
        return False
    clip, why = found
    ok = window.files.load(clip, set_path)
    if ok:
        window.status.tell(f"Opened {Path(set_path).name} on {clip.name}, {why}", 15000)
    return ok
