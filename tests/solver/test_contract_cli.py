"""Acceptance tests of the `defmove` command line as outside tools call it (../shared/specs/cli.md).

Every test runs the installed `defmove` entry point in a subprocess, in a scratch folder, and
checks only what the contract promises: exit status 0 / 2 / 1, a message on stderr naming the
file and the place in it and never a traceback, `info --json` exactly as specified, atomic outputs
(no temporary file left behind, an existing output replaced only by a complete one) and inputs
never modified.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from solver.files.bvh import read_bvh
from solver.kinematics import forward_kinematics
from tests.conftest import SHARED_BVH, SHARED_SPECS, TEST_DATA, shared_bvh_files

DEFMOVE = Path(sys.executable).parent / "defmove"
# A real clip with Poser names (H-Anim-mappable), 43 joints, 592 frames at 120 fps, in cm.
POSER = SHARED_BVH / "cmu_05_11_dance_pirouette.bvh"
# A short real clip (24 frames) for runs that only need to succeed.
SHORT = SHARED_BVH / "bandai_run_normal_001.bvh"
SPEC_EXAMPLE = TEST_DATA / "sets" / "spec_example.json"


def defmove(*args: object, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(DEFMOVE), *map(str, args)],
        capture_output=True,
        text=True,
        encoding="utf-8",
        errors="replace",
        check=False,
        env=env,
    )


def assert_refused(out: subprocess.CompletedProcess, code: int, *needles: object) -> None:
    """Exit `code`, no traceback, and every needle (file, place, reason) named on stderr."""
    assert out.returncode == code, (out.returncode, out.stdout, out.stderr)
    assert "Traceback" not in out.stderr, out.stderr
    assert out.stderr.strip(), "no message on stderr"
    for needle in needles:
        assert str(needle) in out.stderr, (needle, out.stderr)


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def listing(folder: Path) -> list[str]:
    """Every entry of `folder`, hidden ones (temporary files) included."""
    return sorted(os.listdir(folder))


def write_set(path: Path, constraints: list[dict], **fields: object) -> Path:
    doc = {"format": "defmove.constraints", "version": 1, **fields, "constraints": constraints}
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def hold_set(path: Path) -> Path:
    """A valid set that binds on any H-Anim clip: the right wrist holds its trajectory."""
    return write_set(path, [{"name": "hold", "effector": "r_wrist", "priority": 1}])


# ------------------------------------------------------------------------------------ info
def file_order_joints(path: Path) -> list[str]:
    """ROOT / JOINT names in the order the file declares them (read without the library)."""
    text = path.read_bytes().decode("latin-1").replace("\r\n", "\n").replace("\r", "\n")
    hierarchy = re.split(r"^\s*MOTION\s*$", text, flags=re.M | re.I)[0]
    names = re.findall(r"^\s*(?:ROOT|JOINT)[ \t]+(.+?)\s*\{?\s*$", hierarchy, flags=re.M | re.I)
    return [n.encode("latin-1").decode("utf-8", "replace") for n in names]


def declared_frame_time(path: Path) -> float:
    text = path.read_bytes().decode("latin-1")
    return float(re.search(r"Frame\s*Time\s*:\s*(\S+)", text, flags=re.I).group(1))


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_info_json_is_one_object_with_exactly_the_contract_keys(path: Path):
    out = defmove("info", path, "--json")
    assert out.returncode == 0, out.stderr
    doc, end = json.JSONDecoder().raw_decode(out.stdout)
    assert out.stdout[end:].strip() == "", "stdout holds more than one JSON object"
    assert set(doc) == {"frames", "frame_time", "units", "up", "joints"}
    assert isinstance(doc["frames"], int) and not isinstance(doc["frames"], bool)
    assert isinstance(doc["frame_time"], float | int) and not isinstance(doc["frame_time"], bool)
    assert doc["frame_time"] == declared_frame_time(path)
    assert isinstance(doc["units"], str) and doc["up"] in ("x", "y", "z")
    names = [j["name"] for j in doc["joints"]]
    assert names == file_order_joints(path)
    for j in doc["joints"]:
        assert set(j) == {"name", "hanim", "parent", "channels"}
        assert j["hanim"] is None or isinstance(j["hanim"], str)
        assert j["parent"] is None or j["parent"] in names[: names.index(j["name"])]
        assert all(re.fullmatch(r"[XYZ](position|rotation)", c) for c in j["channels"])
    assert sum(j["parent"] is None for j in doc["joints"]) >= 1


def test_info_json_frames_is_the_number_of_rows(tmp_path: Path):
    # "Frames:" says 5 but three rows follow: the rows are the clip.
    clip = tmp_path / "short.bvh"
    clip.write_text(
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\n"
        "MOTION\nFrames: 5\nFrame Time: 0.04\n1 2 3\n4 5 6\n7 8 9\n"
    )
    doc = json.loads(defmove("info", clip, "--json").stdout)
    assert doc["frames"] == 3
    assert doc["joints"] == [
        {
            "name": "Hips",
            "hanim": "humanoid_root",
            "parent": None,
            "channels": ["Xposition", "Yposition", "Zposition"],
        }
    ]


def test_info_json_survives_a_non_utf8_terminal(tmp_path: Path):
    # An outside tool with an ASCII locale still gets valid JSON carrying the non-ASCII name.
    env = {**os.environ, "PYTHONIOENCODING": "ascii", "LC_ALL": "C"}
    out = defmove("info", TEST_DATA / "quirks.bvh", "--json", env=env)
    assert out.returncode == 0, out.stderr
    names = [j["name"] for j in json.loads(out.stdout)["joints"]]
    assert "jnt.01 Épaule" in names


def test_info_on_a_directory_a_missing_file_or_garbage_exits_2(tmp_path: Path):
    garbage = tmp_path / "garbage.bvh"
    garbage.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    empty = tmp_path / "empty.bvh"
    empty.write_bytes(b"")
    cases = [(tmp_path, ()), (tmp_path / "missing.bvh", ("--json",)), (garbage, ()),
             (empty, ("--json",))]  # fmt: skip
    for target, flags in cases:
        out = defmove("info", target, *flags)
        assert_refused(out, 2, target)
        assert out.stdout == ""


@pytest.mark.parametrize("path", sorted(TEST_DATA.glob("bad_*.bvh")), ids=lambda p: p.name)
def test_info_on_a_malformed_file_names_file_and_line(path: Path):
    out = defmove("info", path, "--json")
    assert_refused(out, 2, path)
    if path.stat().st_size:
        assert re.search(r"line \d+", out.stderr), out.stderr


# ------------------------------------------------------------------------------------ validate
def test_validate_accepts_the_spec_example_as_is():
    assert defmove("validate", SPEC_EXAMPLE).returncode == 0


def test_spec_example_is_the_document_printed_in_the_spec():
    spec = (SHARED_SPECS / "constraint-set-v1.md").read_text(encoding="utf-8")
    printed = json.loads(re.search(r"```json\n(.*?)```", spec, flags=re.S).group(1))
    assert json.loads(SPEC_EXAMPLE.read_text(encoding="utf-8")) == printed


def test_validate_the_spec_example_against_a_poser_clip():
    out = defmove("validate", SPEC_EXAMPLE, "--clip", POSER)
    assert out.returncode == 0, out.stderr


def test_validate_refuses_unreadable_and_malformed_sets(tmp_path: Path):
    empty = tmp_path / "empty.json"
    empty.write_bytes(b"")
    latin1 = tmp_path / "latin1.json"
    latin1.write_bytes('{"format": "defmove.constraints", "name": "é"}'.encode("latin-1"))
    utf16 = tmp_path / "utf16.json"
    utf16.write_text('{"format": "defmove.constraints"}', encoding="utf-16")
    for target in (tmp_path, tmp_path / "missing.json", empty, latin1, utf16):
        assert_refused(defmove("validate", target), 2, target)


def test_validate_with_a_bad_clip_names_the_clip(tmp_path: Path):
    for clip in (tmp_path, tmp_path / "missing.bvh", TEST_DATA / "bad_short_row.bvh"):
        assert_refused(defmove("validate", SPEC_EXAMPLE, "--clip", clip), 2, clip)


def test_validate_names_json_path_and_closest_names_for_an_unknown_joint(tmp_path: Path):
    doc = json.loads(SPEC_EXAMPLE.read_text())
    doc["constraints"][0]["goals"][1]["frame"] = "r_elbw"
    bad = tmp_path / "set.json"
    bad.write_text(json.dumps(doc))
    out = defmove("validate", bad, "--clip", POSER)
    assert_refused(out, 2, bad, "constraints[0].goals[1].frame", "r_elbw", "r_elbow")


# ------------------------------------------------------------------------------------ apply
def test_apply_keeps_everything_but_solved_values(tmp_path: Path):
    clip, cset = POSER, tmp_path / "set.json"
    cset.write_bytes(SPEC_EXAMPLE.read_bytes())
    before = {p: sha(p) for p in (clip, cset)}
    out_bvh, report = tmp_path / "out.bvh", tmp_path / "report.json"
    out = defmove("apply", clip, cset, "-o", out_bvh, "--report", report)
    assert out.returncode == 0, out.stderr
    assert {p: sha(p) for p in (clip, cset)} == before, "an input was modified"
    assert listing(tmp_path) == ["out.bvh", "report.json", "set.json"]

    a, b = read_bvh(clip), read_bvh(out_bvh)
    sa, sb = a.skeleton, b.skeleton
    assert sb.names == sa.names and np.array_equal(sb.parents, sa.parents)
    assert np.array_equal(sb.offsets, sa.offsets)
    assert [j.channels for j in sb.joints] == [j.channels for j in sa.joints]
    assert [j.end_sites for j in sb.joints] == [j.end_sites for j in sa.joints]
    assert b.n_frames == a.n_frames and b.frame_time_text == a.frame_time_text
    assert re.search(r"^Frame Time:\s*0\.00833333\s*$", out_bvh.read_text(), flags=re.M)
    # Frames outside every goal's [t0, t3] come out equal to the input at its printed precision.
    t = a.times
    idle = (t <= 1.0) | ((t >= 3.0) & (t <= 4.0)) | (t >= 5.5)
    assert idle.sum() > 100 and (~idle).sum() > 100
    tolerance = 0.5 * 10.0 ** -(a.decimals if a.decimals is not None else 12)
    assert np.abs(b.channels[idle] - a.channels[idle]).max() <= tolerance
    assert not np.allclose(b.channels[~idle], a.channels[~idle])


def test_apply_report_has_exactly_the_contract_shape(tmp_path: Path):
    cset = write_set(
        tmp_path / "set.json",
        [
            {"name": "hold left foot", "effector": "l_ankle", "priority": 1},
            {
                "name": "lift hand",
                "effector": "r_wrist",
                "priority": 3,
                "goals": [{"kind": "offset", "offset": [0, 5, 0], "timing": [0.1, 0.2, 0.3, 0.4]}],
            },
        ],
    )
    report = tmp_path / "report.json"
    out = defmove("apply", SHORT, cset, "-o", tmp_path / "out.bvh", "--report", report)
    assert out.returncode == 0, out.stderr
    doc = json.loads(report.read_text(encoding="utf-8"))
    clip = read_bvh(SHORT)
    contract = {"frames", "frame_time", "solve_seconds", "constraints", "smoothness"}
    assert set(doc) == contract | {"smoothness_summary"}  # the one addition: docs/cli.md
    assert list(doc["smoothness"]) == list(clip.skeleton.names)
    assert all(isinstance(v, float | int) and v >= 0 for v in doc["smoothness"].values())
    assert max(doc["smoothness"].values()) > 0  # measured on the edited clip, not the input
    assert doc["frames"] == clip.n_frames == 24
    assert doc["frame_time"] == declared_frame_time(SHORT)
    assert isinstance(doc["solve_seconds"], float | int) and doc["solve_seconds"] >= 0
    assert [c["name"] for c in doc["constraints"]] == ["hold left foot", "lift hand"]
    assert [c["priority"] for c in doc["constraints"]] == [1, 3]
    for c in doc["constraints"]:
        assert set(c) == {"name", "priority", "unit", "error"}  # "unit": constraint-set v2
        assert c["unit"] == "clip"
        assert len(c["error"]) == clip.n_frames
        assert all(isinstance(e, float | int) and e >= 0 for e in c["error"])
    # 0 where the constraint is not active: the hand goal is active on (0.1, 0.4) s only.
    error = np.array(doc["constraints"][1]["error"])
    inactive = (clip.times <= 0.1) | (clip.times >= 0.4)
    assert np.all(error[inactive] == 0)


def test_apply_accepts_clip_units_auto(tmp_path: Path):
    # m, cm, mm and in are run by test_clip_units_says_how_long_a_clip_unit_is.
    out = defmove("apply", SHORT, hold_set(tmp_path / "s.json"), "-o", tmp_path / "o.bvh",
                  "--clip-units", "auto")  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert read_bvh(tmp_path / "o.bvh").n_frames == 24


def test_apply_refuses_an_unknown_clip_units_value(tmp_path: Path):
    out = defmove("apply", SHORT, hold_set(tmp_path / "s.json"), "-o", tmp_path / "o.bvh",
                  "--clip-units", "furlong")  # fmt: skip
    assert_refused(out, 2, "furlong")
    assert not (tmp_path / "o.bvh").exists()


@pytest.mark.parametrize(("units", "metres"), [("m", 1.0), ("cm", 0.01), ("mm", 0.001),
                                               ("in", 0.0254)])  # fmt: skip
def test_clip_units_says_how_long_a_clip_unit_is(tmp_path: Path, units: str, metres: float):
    # Lift the hips by 10 cm (a set in metres) with the root's translation: reachable at level 1,
    # so the root moves by exactly 0.1 m expressed in the clip units given on the command line.
    lift = {"kind": "offset", "offset": [0.0, 0.1, 0.0], "timing": [0.2, 0.2, 0.5, 0.5]}
    cset = write_set(
        tmp_path / "lift.json",
        [{"name": "lift", "effector": "humanoid_root", "priority": 1, "goals": [lift]}],
        units="m",
    )
    out = defmove("apply", POSER, cset, "-o", tmp_path / "o.bvh", "--clip-units", units)
    assert out.returncode == 0, out.stderr
    a, b = read_bvh(POSER), read_bvh(tmp_path / "o.bvh")
    hip = a.skeleton.names.index("hip")
    pa = forward_kinematics(a.skeleton, a.channels).p_world[:, hip]
    pb = forward_kinematics(b.skeleton, b.channels).p_world[:, hip]
    plateau = (a.times >= 0.2) & (a.times <= 0.5)
    lifted = pb[plateau] - pa[plateau]
    expected = np.array([0.0, 0.1 / metres, 0.0])
    height = 170.0  # the clip stands about 170 units tall; the contract: 6e-5 of the height
    assert np.abs(lifted - expected).max() <= 6e-5 * height, lifted[::10]
    idle = (a.times < 0.2) | (a.times > 0.5)
    assert np.abs(b.channels[idle] - a.channels[idle]).max() <= 0.5e-6 * 10


def test_apply_into_a_missing_folder_exits_2_and_creates_nothing(tmp_path: Path):
    cset = hold_set(tmp_path / "s.json")
    target = tmp_path / "no" / "such" / "out.bvh"
    assert_refused(defmove("apply", SHORT, cset, "-o", target), 2, target)
    assert not (tmp_path / "no").exists()
    report = tmp_path / "missing" / "r.json"
    out = defmove("apply", SHORT, cset, "-o", tmp_path / "o.bvh", "--report", report)
    assert_refused(out, 2, report)
    assert listing(tmp_path) == ["s.json"], "nothing may be written when the report cannot be"


def test_apply_onto_a_directory_exits_2(tmp_path: Path):
    cset = hold_set(tmp_path / "s.json")
    (tmp_path / "d").mkdir()
    assert_refused(defmove("apply", SHORT, cset, "-o", tmp_path / "d"), 2, tmp_path / "d")
    out = defmove("apply", SHORT, cset, "-o", tmp_path / "o.bvh", "--report", tmp_path / "d")
    assert_refused(out, 2, tmp_path / "d")
    assert listing(tmp_path) == ["d", "s.json"] and listing(tmp_path / "d") == []


def test_apply_refuses_to_overwrite_its_own_inputs(tmp_path: Path):
    clip = tmp_path / "clip.bvh"
    clip.write_bytes(SHORT.read_bytes())
    cset = hold_set(tmp_path / "s.json")
    before = {p: sha(p) for p in (clip, cset)}
    assert_refused(defmove("apply", clip, cset, "-o", clip), 2, clip)
    assert_refused(defmove("apply", clip, cset, "-o", tmp_path / "o.bvh", "--report", cset), 2)
    out = defmove("apply", clip, cset, "-o", tmp_path / "o.bvh", "--report", tmp_path / "o.bvh")
    assert_refused(out, 2, tmp_path / "o.bvh")
    assert {p: sha(p) for p in (clip, cset)} == before
    assert listing(tmp_path) == ["clip.bvh", "s.json"]


def test_apply_to_an_empty_output_name_exits_2(tmp_path: Path):
    assert_refused(defmove("apply", SHORT, hold_set(tmp_path / "s.json"), "-o", ""), 2)


@pytest.mark.parametrize(
    "bad_input",
    ["missing_clip", "directory_clip", "bad_clip", "bad_set", "empty_set", "unknown_joint"],
)
def test_a_failing_apply_leaves_the_existing_output_and_no_temp_file(tmp_path, bad_input):
    clip, cset = SHORT, hold_set(tmp_path / "s.json")
    if bad_input == "missing_clip":
        clip = tmp_path / "missing.bvh"
    elif bad_input == "directory_clip":
        clip = tmp_path
    elif bad_input == "bad_clip":
        clip = TEST_DATA / "bad_non_numeric.bvh"
    elif bad_input == "bad_set":
        cset = write_set(tmp_path / "s.json", [{"name": "x", "effector": "r_wrist", "priority": 0}])
    elif bad_input == "empty_set":
        cset.write_bytes(b"")
    else:
        cset = write_set(tmp_path / "s.json", [{"name": "x", "effector": "r_wirst", "priority": 1}])
    out_bvh, report = tmp_path / "out.bvh", tmp_path / "report.json"
    out_bvh.write_text("previous output\n")
    report.write_text("previous report\n")
    out = defmove("apply", clip, cset, "-o", out_bvh, "--report", report)
    assert_refused(out, 2, clip if "clip" in bad_input else cset)
    assert out_bvh.read_text() == "previous output\n"
    assert report.read_text() == "previous report\n"
    assert listing(tmp_path) == ["out.bvh", "report.json", "s.json"]


def test_apply_replaces_an_existing_output_by_a_complete_one(tmp_path: Path):
    out_bvh = tmp_path / "out.bvh"
    out_bvh.write_text("previous output\n")
    out = defmove("apply", SHORT, hold_set(tmp_path / "s.json"), "-o", out_bvh)
    assert out.returncode == 0, out.stderr
    assert read_bvh(out_bvh).n_frames == 24
    assert listing(tmp_path) == ["out.bvh", "s.json"]


# ------------------------------------------------------------------------------------ batch
def test_batch_names_the_failing_clip_and_writes_the_others(tmp_path: Path):
    # The set binds on H-Anim clips; a two-joint chain has no wrist: that clip fails, by name.
    chain = SHARED_BVH / "simple_2joints.bvh"
    cset = hold_set(tmp_path / "s.json")
    out_dir = tmp_path / "out"
    out = defmove("batch", cset, SHORT, chain, TEST_DATA / "bad_short_row.bvh", "-o", out_dir)
    assert_refused(out, 2, chain, "constraints[0].effector", "bad_short_row.bvh", "line")
    assert listing(out_dir) == [SHORT.name]
    assert read_bvh(out_dir / SHORT.name).n_frames == 24


def test_batch_with_a_bad_set_writes_nothing(tmp_path: Path):
    cset = write_set(tmp_path / "s.json", [{"name": "x", "effector": "r_wrist", "priority": 0}])
    out = defmove("batch", cset, SHORT, "-o", tmp_path / "out")
    assert_refused(out, 2, cset, "constraints[0].priority")
    assert not (tmp_path / "out").exists() or listing(tmp_path / "out") == []


def test_batch_onto_a_file_exits_2(tmp_path: Path):
    not_a_folder = tmp_path / "out"
    not_a_folder.write_text("a file\n")
    out = defmove("batch", hold_set(tmp_path / "s.json"), SHORT, "-o", not_a_folder)
    assert_refused(out, 2, not_a_folder)
    assert not_a_folder.read_text() == "a file\n"


def test_batch_never_overwrites_an_input_clip(tmp_path: Path):
    # Writing into the clips' own folder would replace each input by its edit.
    clip = tmp_path / SHORT.name
    clip.write_bytes(SHORT.read_bytes())
    before = sha(clip)
    out = defmove("batch", hold_set(tmp_path / "s.json"), clip, "-o", tmp_path)
    assert_refused(out, 2, clip)
    assert sha(clip) == before
    assert listing(tmp_path) == [SHORT.name, "s.json"]


# ------------------------------------------------------------------------------------ interrupts
# Runs `defmove` in a fresh interpreter whose fsync (inside the atomic write, after the data is in
# the temporary file and before the rename) first sends the process a SIGTERM: the run is
# interrupted mid-write, deterministically.
KILL_MID_WRITE = """
import os, signal, sys
import solver.cli.main
real_fsync = os.fsync
def fsync(fd):
    os.kill(os.getpid(), signal.SIGTERM)
    real_fsync(fd)
os.fsync = fsync
sys.exit(solver.cli.main.main(sys.argv[1:]))
"""


def test_sigterm_mid_write_leaves_no_temp_file_and_the_old_output(tmp_path: Path):
    cset = hold_set(tmp_path / "s.json")
    out_bvh = tmp_path / "out.bvh"
    out_bvh.write_text("previous output\n")
    args = ["apply", SHORT, cset, "-o", out_bvh]
    out = subprocess.run(
        [sys.executable, "-c", KILL_MID_WRITE, *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 143, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr and "interrupted" in out.stderr
    assert out_bvh.read_text() == "previous output\n"
    assert listing(tmp_path) == ["out.bvh", "s.json"]


def test_sigterm_during_batch_leaves_only_complete_outputs(tmp_path: Path):
    clips = []
    for i in range(6):
        clips.append(tmp_path / f"clip{i}.bvh")
        clips[-1].write_bytes(SHORT.read_bytes())
    out_dir = tmp_path / "out"
    cset = hold_set(tmp_path / "s.json")
    args = [str(DEFMOVE), "batch", cset, *clips, "-o", out_dir, "--jobs", "1"]
    # A session of its own, so that a worker left behind can be killed with its group.
    with subprocess.Popen(
        list(map(str, args)), stderr=subprocess.PIPE, text=True, start_new_session=True
    ) as proc:
        first = proc.stderr.readline()  # the first clip is done: the batch is under way
        proc.terminate()
        try:
            rest = proc.communicate(timeout=60)[1]
        except subprocess.TimeoutExpired:  # orphaned workers still hold stderr open
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail("a batch worker outlived its terminated parent")
        code = proc.returncode
    assert "Traceback" not in first + rest
    assert code in (0, 143), (code, first, rest)  # 0 only if every clip was already done
    written = listing(out_dir)
    assert all(name.endswith(".bvh") and not name.startswith(".") for name in written), written
    for name in written:
        assert read_bvh(out_dir / name).n_frames == 24


def test_an_edit_of_a_coarsely_printed_clip_is_written_in_full(tmp_path: Path):
    # pfnn_hierarchy_meters_crlf.bvh prints one decimal, in metres: a 3 cm lift of the hips must
    # reach the file, not be rounded to the source's 10 cm steps.
    clip = SHARED_BVH / "pfnn_hierarchy_meters_crlf.bvh"
    lift = {"kind": "offset", "offset": [0.0, 0.03, 0.0], "timing": [0.5, 0.5, 1.0, 1.0]}
    cset = write_set(
        tmp_path / "lift.json",
        [{"name": "lift", "effector": "humanoid_root", "priority": 1, "goals": [lift]}],
        units="m",
    )
    out = defmove("apply", clip, cset, "-o", tmp_path / "o.bvh")
    assert out.returncode == 0, out.stderr
    a, b = read_bvh(clip), read_bvh(tmp_path / "o.bvh")
    assert a.decimals == 1
    root = a.skeleton.names.index("Hips")
    pa = forward_kinematics(a.skeleton, a.channels).p_world[:, root]
    pb = forward_kinematics(b.skeleton, b.channels).p_world[:, root]
    plateau = (a.times >= 0.5) & (a.times <= 1.0)
    assert np.abs(pb[plateau] - pa[plateau] - [0.0, 0.03, 0.0]).max() <= 1e-4  # 0.1 mm
    assert np.array_equal(b.channels[~plateau], a.channels[~plateau])
