"""Blender's own glTF importer on our exports: an armature with the clip's bones, whose animation
puts every bone head where the project's FK puts the joint (docs/gltf.md).

Blender is not a dependency: set DEFMOVE_BLENDER_PYTHON to a Python that has the `bpy` module
(`python3.11 -m venv /tmp/bpy && /tmp/bpy/bin/pip install bpy==5.0.1`, a separate environment:
bpy pins its own numpy). Without it these tests skip.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from solver.files.bvh import read_bvh
from solver.files.gltf import write_gltf
from solver.files.units import UNIT_METRES, clip_units
from solver.kinematics import forward_kinematics
from tests.conftest import SHARED_BVH
from tests.solver.test_gltf import EXPECTED_AXES

BLENDER_PYTHON = os.environ.get("DEFMOVE_BLENDER_PYTHON")
SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "blender_import.py"
pytestmark = pytest.mark.skipif(
    not BLENDER_PYTHON, reason="DEFMOVE_BLENDER_PYTHON (a Python with bpy) is not set"
)


def blender_import(path: Path, times: list[float]) -> dict:
    run = subprocess.run(
        [BLENDER_PYTHON, str(SCRIPT), str(path), ",".join(map(repr, times))],
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )
    lines = [line for line in run.stdout.splitlines() if line.startswith("RESULT")]
    assert run.returncode == 0 and lines, run.stderr[-3000:]
    return json.loads(lines[-1][len("RESULT") :])


@pytest.mark.parametrize(
    "name", ["fair1_jumping_zup.bvh", "cmu_05_11_dance_pirouette.bvh", "bandai_walk_normal_001.bvh"]
)
def test_blender_builds_an_armature_whose_animation_matches_the_fk(tmp_path, name):
    clip = read_bvh(SHARED_BVH / name)
    units = clip_units(clip)
    out = tmp_path / f"{Path(name).stem}.glb"
    write_gltf(clip, out, units)
    frames = sorted({0, 1, clip.n_frames // 3, clip.n_frames // 2, clip.n_frames - 1})
    got = blender_import(out, [f * clip.frame_time for f in frames])
    assert got["armatures"] == 1, got["objects"]
    sk = clip.skeleton
    parents = [sk.names[p] if p >= 0 else None for p in sk.parents]
    assert sorted(map(tuple, got["bones"])) == sorted(zip(sk.names, parents, strict=True))
    assert got["frame_range"][1] == pytest.approx(clip.duration * got["fps"], abs=1e-3)
    p = forward_kinematics(sk, clip.channels[frames]).p_world * UNIT_METRES[units.name]
    gltf = p @ EXPECTED_AXES[units.up].T
    blender = np.stack([gltf[..., 0], -gltf[..., 2], gltf[..., 1]], axis=-1)  # Y up -> Z up
    for k, heads in enumerate(got["heads"]):
        for j, joint in enumerate(sk.names):
            assert np.abs(np.array(heads[joint]) - blender[k, j]).max() <= 1e-5, (name, k, joint)
