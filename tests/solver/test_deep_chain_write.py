"""A deep chain is written in a size linear in its joints (issue 13).

Indentation grew one tab per level, so a 10,000-joint chain (0.5 MB read) was written as 251 MB.
Lines are now indented one tab per level down to MAX_INDENT levels and no further: every real
rig (at most a dozen levels) is written exactly as before.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from solver.clip import Clip
from solver.files.bvh import format_bvh, parse_bvh
from solver.files.bvh_writer import MAX_INDENT
from solver.skeleton import Joint, Skeleton
from tests.conftest import shared_bvh_files

DEFMOVE = Path(sys.executable).parent / "defmove"
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")


def chain(n: int, frames: int = 2) -> Clip:
    joints = [Joint("J0", -1, (0.0, 0.0, 0.0), ROOT_CHANNELS)]
    joints += [
        Joint(f"J{i}", i - 1, (0.0, 1.0, 0.0), ("Zrotation", "Xrotation", "Yrotation"))
        for i in range(1, n)
    ]
    joints[-1] = Joint(joints[-1].name, n - 2, (0.0, 1.0, 0.0), joints[-1].channels, ((0, 1, 0),))
    skeleton = Skeleton(joints)
    return Clip(skeleton, np.zeros((frames, skeleton.n_channels)), frame_time=0.01)


def nesting_levels(text: str) -> list[tuple[int, int]]:
    """(leading tabs, brace depth) of every hierarchy line."""
    out, depth = [], 0
    for line in text.split("MOTION")[0].splitlines()[1:]:
        stripped = line.lstrip("\t")
        if stripped == "}":
            depth -= 1
        out.append((len(line) - len(stripped), depth))
        if stripped == "{":
            depth += 1
    return out


def test_a_10000_joint_chain_is_written_in_linear_size():
    sizes = {n: len(format_bvh(chain(n)).encode()) for n in (1_000, 10_000)}
    assert sizes[10_000] < 300 * 10_000  # bytes per joint, whatever the depth
    assert sizes[10_000] / sizes[1_000] < 10.5  # ten times the joints, ten times the bytes


def test_indentation_follows_depth_down_to_the_cap():
    clip = chain(MAX_INDENT + 20)
    text = format_bvh(clip)
    for tabs, depth in nesting_levels(text):
        assert tabs == min(depth, MAX_INDENT)
    assert parse_bvh(text).skeleton.parents.tolist() == clip.skeleton.parents.tolist()


def test_real_rigs_are_indented_one_tab_per_level():
    for path in shared_bvh_files():
        text = format_bvh(parse_bvh(path.read_bytes().decode("latin-1"), str(path)))
        levels = nesting_levels(text)
        assert max(depth for _, depth in levels) < MAX_INDENT, path.name
        assert all(tabs == depth for tabs, depth in levels), path.name


def test_apply_writes_a_deep_chain_back_in_linear_size(tmp_path: Path):
    n = 2_000
    flat = re.sub(r"(?m)^\t+", "", format_bvh(chain(n)))  # the smallest text of that chain
    clip = tmp_path / "chain.bvh"
    clip.write_text(flat)
    cset = tmp_path / "empty.json"
    cset.write_text('{"format": "defmove.constraints", "version": 1, "constraints": []}')
    out = subprocess.run(
        [str(DEFMOVE), "apply", clip, cset, "-o", tmp_path / "out.bvh"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    written = (tmp_path / "out.bvh").stat().st_size
    assert written < 6 * len(flat.encode()), (written, len(flat))
    before = (n - 1) * n // 2 * 5  # what one tab per level costs: 5 lines per joint
    assert written < before / 10
