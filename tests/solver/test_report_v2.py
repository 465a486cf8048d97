"""The report of v2 sets (constraint-set-v2.md): each constraint's "unit", angles in degrees,
an aim's frames without direction written null, and NaN let through only there; `defmove
validate` on v2 sets and the masses warning on stderr."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from solver.cli.report import check_finite_result, dump_report, edit_report
from solver.clip import Clip
from solver.errors import NonFiniteOutputError
from solver.files.bvh import read_bvh
from solver.sets.binding import bind_constraint_set
from solver.sets.io import constraint_set_from_dict
from tests.conftest import SHARED_BVH
from tests.solver.skeletons import right_arm_skeleton

CMU = SHARED_BVH / "cmu_01_01_jump.bvh"


@dataclass
class _Result:
    clip: Clip
    errors: np.ndarray


def _clip(frames: int = 4) -> Clip:
    skel = right_arm_skeleton()
    return Clip(skel, np.zeros((frames, skel.n_channels)), 1 / 30)


def _bound(clip: Clip, units: str = "clip"):
    doc = {
        "format": "defmove.constraints",
        "version": 2,
        "units": units,
        "constraints": [
            {"name": "hand", "effector": "RHand", "priority": 1},
            {"name": "turn", "effector": "RHand", "priority": 1, "constrain": "orientation"},
            {"name": "look", "effector": "Spine", "priority": 2, "constrain": {"aim": [0, 0, 1]}},
            {"name": "balance", "effector": "centre_of_mass", "priority": 1},
        ],
    }
    return bind_constraint_set(constraint_set_from_dict(doc), clip, clip_units="cm")


def test_each_constraint_says_its_unit_and_aim_nan_is_null():
    clip = _clip()
    bound = _bound(clip, units="m")
    errors = np.array(
        [[0.1, 2.0, np.nan, 0.0], [0.2, 3.0, 1.5, 0.01], [0.0, 0.0, np.nan, 0.0], [0, 0, 0, 0]]
    )
    check_finite_result(_Result(clip, errors), "clip.bvh", "set.json", bound)
    doc = edit_report(clip, clip, bound, errors, 0.1, units="m")
    units = {c["name"]: c["unit"] for c in doc["constraints"]}
    assert units == {"hand": "m", "turn": "deg", "look": "deg", "balance": "m"}
    look = doc["constraints"][2]["error"]
    assert look == [None, 1.5, None, 0.0]
    text = dump_report(doc, "report.json")  # strict JSON: null, never NaN
    assert "NaN" not in text and json.loads(text)["constraints"][2]["error"][0] is None
    assert doc["constraints"][1]["error"] == [2.0, 3.0, 0.0, 0.0]  # degrees, as given


def test_unit_defaults_to_clip():
    clip = _clip()
    doc = edit_report(clip, clip, _bound(clip), np.zeros((4, 4)), 0.0)
    assert [c["unit"] for c in doc["constraints"]] == ["clip", "deg", "deg", "clip"]


@pytest.mark.parametrize(
    ("column", "value"),
    [(0, np.nan), (1, np.nan), (3, np.nan), (2, np.inf), (2, -np.inf), (0, np.inf)],
)
def test_non_finite_errors_other_than_an_aims_nan_are_refused(column, value):
    clip = _clip()
    errors = np.zeros((4, 4))
    errors[2, column] = value
    with pytest.raises(NonFiniteOutputError) as info:
        check_finite_result(_Result(clip, errors), "clip.bvh", "set.json", _bound(clip))
    assert info.value.where == "frame 2" and f"constraint {column}" in str(info.value)


def test_without_the_bound_set_every_nan_is_refused():
    clip = _clip()
    errors = np.zeros((4, 4))
    errors[1, 2] = np.nan
    with pytest.raises(NonFiniteOutputError):
        check_finite_result(_Result(clip, errors), "clip.bvh", "set.json")


def test_a_nan_in_a_non_aim_report_column_is_still_refused_by_the_writer():
    clip = _clip()
    errors = np.zeros((4, 4))
    errors[0, 1] = np.nan  # an orientation: the report keeps the float, the writer refuses
    doc = edit_report(clip, clip, _bound(clip), errors, 0.0)
    with pytest.raises(NonFiniteOutputError) as info:
        dump_report(doc, "report.json")
    assert info.value.where == "constraints[1].error[0]"


# ------------------------------------------------------------------------ the command line
def _defmove(*args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "solver.cli", *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
    )


def _write(path: Path, doc: dict) -> Path:
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


V2_SET = {
    "format": "defmove.constraints",
    "version": 2,
    "constraints": [
        {
            "name": "palm",
            "effector": "l_wrist",
            "priority": 1,
            "constrain": "orientation",
            "goals": [{"kind": "turn", "rotation": [0, 0, 0, 1], "timing": [0, 0, 1, 1]}],
        },
        {"name": "balance", "effector": "centre_of_mass", "priority": 1},
    ],
}


def test_validate_takes_a_v2_set_against_a_clip(tmp_path):
    path = _write(tmp_path / "v2.json", V2_SET)
    out = _defmove("validate", path, "--clip", CMU)
    assert out.returncode == 0, out.stderr
    assert "valid and matches" in out.stdout and out.stderr == ""


def test_validate_refuses_a_v2_field_in_a_v1_file_with_exit_2(tmp_path):
    path = _write(tmp_path / "v1.json", {**V2_SET, "version": 1})
    out = _defmove("validate", path)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "constraints[0].constrain" in out.stderr and "needs version 2" in out.stderr


def test_validate_refuses_an_unknown_mass_joint_with_exit_2(tmp_path):
    path = _write(tmp_path / "m.json", {**V2_SET, "masses": {"LeftUpLegg": 1}})
    out = _defmove("validate", path, "--clip", CMU)
    assert out.returncode == 2 and "masses.LeftUpLegg" in out.stderr
    assert "LeftUpLeg" in out.stderr


def test_validate_says_when_masses_fall_back_to_bone_length(tmp_path):
    doc = {
        "format": "defmove.constraints",
        "version": 2,
        "constraints": [{"name": "balance", "effector": "centre_of_mass", "priority": 1}],
    }
    path = _write(tmp_path / "com.json", doc)
    clip = SHARED_BVH / "sinusoidal_4joints_60fps.bvh"
    assert read_bvh(clip).skeleton.n_joints == 4
    out = _defmove("validate", path, "--clip", clip)
    assert out.returncode == 0, out.stderr
    assert "bone length" in out.stderr and "de Leva" in out.stderr and "masses" in out.stderr


def test_apply_solves_the_bundled_v2_demo_and_reports_degrees(tmp_path):
    """`defmove apply` on the v2 demo: the clip written, every level met (degrees for the palm
    and the look-at, clip units for the rest), the smoothness summary in the report."""
    from tests.solver.test_cli import REPO, defmove

    out, report = tmp_path / "out.bvh", tmp_path / "report.json"
    res = defmove(
        "apply",
        str(REPO / "resources" / "demo_dance.bvh"),
        str(REPO / "resources" / "demo_v2.json"),
        "-o",
        str(out),
        "--report",
        str(report),
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(report.read_text())
    units = {c["name"]: c["unit"] for c in doc["constraints"]}
    assert units["left palm flat"] == units["look at the left hand"] == "deg"
    assert units["balance"] == units["left foot"] == "clip"
    from solver.files.units import skeleton_size

    size = skeleton_size(read_bvh(REPO / "resources" / "demo_dance.bvh").skeleton)
    for c in doc["constraints"]:
        worst = max(e for e in c["error"] if e is not None)
        assert worst < (0.01 if c["unit"] == "deg" else 6e-5 * size), c["name"]
    assert max(doc["smoothness"].values()) < 5.0
    assert out.read_bytes().startswith(b"HIERARCHY")
