"""Autosave of unsaved constraint edits, offered back when the same clip is opened again.

One file per clip (named by a hash of the clip's absolute path) in the autosave folder, holding
the clip path, the set's own path (if it had one) and the set as constraint-set v1 JSON. Written
atomically; removed when the edits are saved, discarded or the editor closes cleanly, and
moved with a set kept onto another clip. One whose set its own set file holds (the edits were
saved after all) is stale: dropped, not offered. Nothing here imports Qt.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

from solver.errors import InputError
from solver.files.atomic import atomic_write_text
from solver.sets.io import dump_constraint_set, load_constraint_set, parse_constraint_set
from solver.sets.model import ConstraintSet


@dataclass(frozen=True)
class Autosave:
    clip_path: str
    set_path: str | None
    cset: ConstraintSet
    mtime: float


def autosave_file(folder: str | os.PathLike[str], clip_path: str | os.PathLike[str]) -> Path:
    """Where the autosave of edits on `clip_path` lives."""
    key = hashlib.sha1(os.path.abspath(str(clip_path)).encode("utf-8")).hexdigest()[:16]
    return Path(folder) / f"autosave-{key}.json"


def write_autosave(
    folder: str | os.PathLike[str], clip_path: str, set_path: str | None, cset: ConstraintSet
) -> Path:
    path = autosave_file(folder, clip_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "clip": os.path.abspath(clip_path),
        "set_path": set_path,
        "set": json.loads(dump_constraint_set(cset)),
    }
    atomic_write_text(path, json.dumps(doc, indent=1))
    return path


def read_autosave(folder: str | os.PathLike[str], clip_path: str) -> Autosave | None:
    """The autosave for `clip_path`, or None (none, unreadable, or for another clip)."""
    path = autosave_file(folder, clip_path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("clip") != os.path.abspath(clip_path):
            return None
        cset = parse_constraint_set(json.dumps(doc["set"]), str(path))
        return Autosave(doc["clip"], doc.get("set_path"), cset, path.stat().st_mtime)
    except (OSError, ValueError, KeyError, TypeError, InputError):
        return None


def saved_since(saved: Autosave) -> bool:
    """The set file the autosave names holds the autosaved set: its edits were saved after
    all, and the autosave is stale."""
    if saved.set_path is None:
        return False
    try:
        return load_constraint_set(saved.set_path) == saved.cset
    except (OSError, UnicodeDecodeError, InputError):
        return False


def remove_autosave(folder: str | os.PathLike[str], clip_path: str | None) -> None:
    if clip_path:
        with contextlib.suppress(FileNotFoundError):
            autosave_file(folder, clip_path).unlink()
