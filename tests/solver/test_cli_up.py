"""`--up` on info, apply and batch, `info --clip-units` (the contract's spelling) beside the older
`info --units`, and `defmove info … | head` ending quietly (issue 8, items 1 and 7)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from solver.files.bvh import read_bvh
from solver.kinematics import forward_kinematics
from tests.conftest import SHARED_BVH
from tests.solver.test_contract_cli import DEFMOVE, defmove, write_set

CLIP = SHARED_BVH / "bandai_run_normal_001.bvh"  # 24 frames, cm, Y-up


def info_json(*args: object) -> dict:
    out = defmove("info", CLIP, "--json", *args)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.parametrize("flag", ["--clip-units", "--units"])
def test_info_takes_clip_units_and_units(flag: str):
    assert info_json()["units"] == "cm"
    assert info_json(flag, "mm")["units"] == "mm"


@pytest.mark.parametrize("up", ["x", "-y", "z", "-z"])
def test_info_up_override_signed(up: str):
    assert info_json(f"--up={up}")["up"] == up
    assert info_json("--up", up)["up"] == up  # "--up -y" too, though -y looks like an option
    assert info_json()["up"] == "y"


def test_info_refuses_an_unknown_up_axis():
    out = defmove("info", CLIP, "--up", "w")
    assert out.returncode == 2 and "--up" in out.stderr and "-z" in out.stderr


def lift_set(path: Path) -> Path:
    # Lift the hips 10 cm (a set in metres): how far that is in clip units depends on the unit
    # the clip is judged to be in, and that on the up axis its height is measured along.
    lift = {"kind": "offset", "offset": [0.0, 0.1, 0.0], "timing": [0.1, 0.1, 0.6, 0.6]}
    return write_set(
        path,
        [{"name": "lift", "effector": "humanoid_root", "priority": 1, "goals": [lift]}],
        units="m",
    )


def hips_lift(out: Path) -> float:
    a, b = read_bvh(CLIP), read_bvh(out)
    hips = a.skeleton.names.index("Hips")
    pa = forward_kinematics(a.skeleton, a.channels).p_world[:, hips]
    pb = forward_kinematics(b.skeleton, b.channels).p_world[:, hips]
    plateau = (a.times >= 0.15) & (a.times <= 0.55)
    return float(np.median(pb[plateau, 1] - pa[plateau, 1]))


def test_apply_and_batch_up_reaches_the_units(tmp_path: Path):
    cset = lift_set(tmp_path / "lift.json")
    runs = {"auto": [], "y": [], "z": ["--clip-units", "auto"]}
    for up, extra in runs.items():
        out = defmove("apply", CLIP, cset, "-o", tmp_path / f"{up}.bvh", "--up", up, *extra)
        assert out.returncode == 0, out.stderr
    assert hips_lift(tmp_path / "auto.bvh") == pytest.approx(10.0, abs=0.05)  # cm
    assert (tmp_path / "auto.bvh").read_bytes() == (tmp_path / "y.bvh").read_bytes()
    # Measured along z (front to back), the figure is 59 units deep: inches, so 0.1 m is 3.94.
    assert hips_lift(tmp_path / "z.bvh") == pytest.approx(100 / 25.4, abs=0.05)
    out = defmove("batch", cset, CLIP, "-o", tmp_path / "batch", "--up", "z", "--jobs", "1")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "batch" / CLIP.name).read_bytes() == (tmp_path / "z.bvh").read_bytes()


def test_info_piped_into_head_ends_quietly(tmp_path: Path):
    # A 3,000-joint chain: the listing (about 200 KB) is far over a pipe's buffer, so `head`
    # closes the pipe while defmove is still writing.
    n = 3000
    text = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"
    text += "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 1 Zrotation\n" for i in range(1, n))
    text += "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * n
    text += "MOTION\nFrames: 1\nFrame Time: 0.1\n" + " ".join(["0"] * (n + 2)) + "\n"
    clip = tmp_path / "long.bvh"
    clip.write_text(text)
    for args in (" --up y --clip-units m", " --up y --units m --json"):  # no detection notes
        out = subprocess.run(
            ["bash", "-c", f"set -o pipefail; '{DEFMOVE}' info '{clip}'{args} | head -n 3"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert out.returncode == 0, out.stderr
        assert out.stderr == ""
        assert len(out.stdout.splitlines()) == 3
