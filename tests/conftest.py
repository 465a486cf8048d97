"""Shared test fixtures: where the real BVH files of ../shared live; constraint-set documents."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests on a fixed sequence of examples, so a submission's verdict does not
# depend on the draw; locally they explore afresh on every run (and keep failures in .hypothesis/).
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

# The signal tests send SIGINT to `defmove` as a terminal's Ctrl-C would. A runner started as a
# background job of a non-interactive shell inherits SIGINT ignored; an ignored signal stays
# ignored across exec, and defmove keeps it so (as `nohup` asks), so its batch would run on to
# the end. The children are to start as from a terminal: SIGINT at its default.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

REPO = Path(__file__).resolve().parents[1]
SHARED_BVH = REPO.parent / "shared" / "data" / "bvh"
SHARED_SPECS = REPO.parent / "shared" / "specs"
TEST_DATA = Path(__file__).resolve().parent / "data"


def shared_bvh_files() -> list[Path]:
    """Every real BVH file of ../shared/data/bvh (the test fails loudly if the folder is gone)."""
    files = sorted(SHARED_BVH.glob("*.bvh"))
    if not files:
        raise RuntimeError(f"no BVH files under {SHARED_BVH}: ../shared must sit beside the repo")
    return files


@pytest.fixture(scope="session")
def shared_bvh_dir() -> Path:
    return SHARED_BVH


def set_document(**fields) -> dict:
    """A constraint-set JSON document (format 1, no constraints) with top-level `fields` set."""
    return {"format": "defmove.constraints", "version": 1, "constraints": [], **fields}


def write_set_document(path: Path, **fields) -> Path:
    """`set_document(**fields)` written to `path` as JSON; returns `path`."""
    path.write_text(json.dumps(set_document(**fields)), encoding="utf-8")
    return path
