"""`defmove` through a subprocess, as outside tools call it (contract: ../shared/specs/cli.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from solver.files.bvh import read_bvh
from tests.conftest import SHARED_BVH, shared_bvh_files
from tests.solver.processes import run_python

REPO = Path(__file__).resolve().parents[2]
DEMO_CLIP = REPO / "resources" / "demo_dance.bvh"
DEMO_SET = REPO / "resources" / "demo_constraints.json"


def defmove(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "solver.cli", *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        cwd=cwd,
    )


def assert_clean_failure(out: subprocess.CompletedProcess, code: int, *needles: str) -> None:
    assert out.returncode == code, (out.returncode, out.stdout, out.stderr)
    assert "Traceback" not in out.stderr
    for needle in needles:
        assert needle in out.stderr, out.stderr


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_info_json_matches_the_contract(path: Path):
    out = defmove("info", path, "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    clip = read_bvh(path)
    assert doc["frames"] == clip.n_frames
    assert doc["frame_time"] == pytest.approx(clip.frame_time)
    assert doc["units"] in {"m", "cm", "mm", "in", "cmu"}
    assert doc["up"] in {"x", "y", "z"}
    assert [j["name"] for j in doc["joints"]] == list(clip.skeleton.names)
    for joint, j in zip(clip.skeleton.joints, doc["joints"], strict=True):
        assert j["channels"] == list(joint.channels)
        assert j["parent"] == (clip.skeleton.names[joint.parent] if joint.parent >= 0 else None)
        assert j["hanim"] is None or isinstance(j["hanim"], str)


def test_info_names_hanim_joints_of_the_demo():
    doc = json.loads(defmove("info", DEMO_CLIP, "--json").stdout)
    hanim = {j["name"]: j["hanim"] for j in doc["joints"]}
    assert hanim["rForeArm"] == "r_elbow"
    assert hanim["lShldr"] == "l_shoulder"
    assert doc["units"] == "cm" and doc["up"] == "y"


def test_info_text_lists_every_joint():
    out = defmove("info", SHARED_BVH / "mocapbank_19joints_crlf.bvh")
    assert out.returncode == 0, out.stderr
    assert "455 frames" in out.stdout
    assert "LeftWrist" in out.stdout and "l_radiocarpal" in out.stdout


def test_info_on_a_malformed_file_exits_2_with_file_and_line(tmp_path: Path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition\n}\n")
    assert_clean_failure(defmove("info", bad), 2, str(bad), "line")


def test_info_on_a_missing_file_exits_2(tmp_path: Path):
    assert_clean_failure(defmove("info", tmp_path / "nope.bvh"), 2, "nope.bvh")


def test_apply_writes_clip_and_report(tmp_path: Path):
    out_bvh, report = tmp_path / "out.bvh", tmp_path / "report.json"
    out = defmove("apply", DEMO_CLIP, DEMO_SET, "-o", out_bvh, "--report", report)
    assert out.returncode == 0, out.stderr
    original, edited = read_bvh(DEMO_CLIP), read_bvh(out_bvh)
    assert edited.skeleton.names == original.skeleton.names
    assert edited.n_frames == original.n_frames
    assert edited.frame_time_text == original.frame_time_text
    assert not (edited.channels == original.channels).all()  # the set does edit the clip
    doc = json.loads(report.read_text())
    assert doc["frames"] == original.n_frames
    assert doc["frame_time"] == pytest.approx(original.frame_time)
    assert doc["solve_seconds"] >= 0
    cset = json.loads(DEMO_SET.read_text())
    assert [c["name"] for c in doc["constraints"]] == [c["name"] for c in cset["constraints"]]
    for c in doc["constraints"]:
        assert len(c["error"]) == original.n_frames
        assert all(e >= 0 for e in c["error"])


def test_apply_with_a_bad_set_touches_no_output(tmp_path: Path):
    out_bvh = tmp_path / "out.bvh"
    out_bvh.write_text("keep me")
    bad_set = tmp_path / "set.json"
    bad_set.write_text('{"format": "defmove.constraints", "version": 1, "constraints": [{}]}')
    assert_clean_failure(defmove("apply", DEMO_CLIP, bad_set, "-o", out_bvh), 2, "constraints[0]")
    assert out_bvh.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bvh", "set.json"]


def test_apply_refuses_a_misspelt_joint_with_suggestions(tmp_path: Path):
    doc = json.loads(DEMO_SET.read_text())
    doc["constraints"][0]["effector"] = "rForeArn"
    bad_set = tmp_path / "set.json"
    bad_set.write_text(json.dumps(doc))
    out = defmove("apply", DEMO_CLIP, bad_set, "-o", tmp_path / "o.bvh")
    assert_clean_failure(out, 2, "constraints[0].effector", "rForeArm")
    assert not (tmp_path / "o.bvh").exists()


def test_apply_with_an_empty_set_reproduces_the_input(tmp_path: Path):
    empty = tmp_path / "empty.json"
    empty.write_text('{"format": "defmove.constraints", "version": 1, "constraints": []}')
    src = SHARED_BVH / "pybvh_test2_yxz_crlf.bvh"
    out = defmove("apply", src, empty, "-o", tmp_path / "o.bvh")
    assert out.returncode == 0, out.stderr
    a, b = read_bvh(src), read_bvh(tmp_path / "o.bvh")
    assert (a.channels == b.channels).all()


def test_validate_good_and_bad(tmp_path: Path):
    assert defmove("validate", DEMO_SET).returncode == 0
    assert defmove("validate", DEMO_SET, "--clip", DEMO_CLIP).returncode == 0
    # The demo set names Poser joints; a Biovision clip lacks them unless H-Anim names are used.
    out = defmove("validate", DEMO_SET, "--clip", SHARED_BVH / "simple_2joints.bvh")
    assert_clean_failure(out, 2, "effector")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    assert_clean_failure(defmove("validate", bad), 2, str(bad))


def _lines_of_every_reader(tmp_path: Path, doc: dict, path: Path, marker: str):
    """`doc` written to `path`, then read by validate (with the demo clip), apply and batch,
    each of which must succeed: (command, its stderr lines holding `marker`) for each."""
    path.write_text(json.dumps(doc), encoding="utf-8")
    runs = {
        "validate": defmove("validate", path, "--clip", DEMO_CLIP),
        "apply": defmove("apply", DEMO_CLIP, path, "-o", tmp_path / "a.bvh"),
        "batch": defmove("batch", path, DEMO_CLIP, "-o", tmp_path / "out", "--jobs", "1"),
    }
    for command, out in runs.items():
        assert out.returncode == 0, (command, out.stderr)
        yield command, [line for line in out.stderr.splitlines() if marker in line]


def test_a_misspelt_field_is_warned_about_once(tmp_path: Path):
    # An unknown field is kept and ignored (the format may grow), so a misspelt
    # "hold_when_inactve" silently leaves the hold on: every command that reads the set says so.
    doc = json.loads(DEMO_SET.read_text(encoding="utf-8"))
    doc["constraints"][2]["hold_when_inactve"] = False
    doc["constraints"][2]["goals"][0]["timimg"] = [0, 0, 1, 1]
    doc["x_editor"] = {"view": 1}  # a tool's own field: not a misspelling, no warning
    typo = tmp_path / "typo.json"
    for command, lines in _lines_of_every_reader(tmp_path, doc, typo, "unknown field"):
        assert lines == [
            f"defmove: {typo}: constraints[2].hold_when_inactve: unknown field, ignored "
            "(did you mean 'hold_when_inactive'?)",
            f"defmove: {typo}: constraints[2].goals[0].timimg: unknown field, ignored "
            "(did you mean 'timing'?)",
        ], (command, lines)


def test_a_clip_refused_by_the_set_gets_the_refusal_alone(tmp_path: Path):
    # demo_v2 balances the centre of mass and names l_ankle: on a two-joint chain the refusal
    # of l_ankle comes alone, with no word on how that clip's centre of mass would be weighed.
    clip = SHARED_BVH / "simple_2joints.bvh"
    out = defmove("batch", REPO / "resources" / "demo_v2.json", clip, "-o", tmp_path / "out")
    assert_clean_failure(out, 2, "constraints[0].effector: unknown joint 'l_ankle'")
    assert "no H-Anim joint for" not in out.stderr and "de Leva" not in out.stderr, out.stderr


CHAIN3 = REPO / "tests" / "data" / "chain3.bvh"  # Hips, Thigh, Shin: too few to judge units


def _refusing(tmp_path: Path, command: str) -> list[object]:
    """`command` with demo_reach (in cm: the clip's units are detected, with a warning on these
    chains) on a chain that has none of its joints."""
    reach, two = REPO / "resources" / "demo_reach.json", SHARED_BVH / "simple_2joints.bvh"
    return {
        "apply": ["apply", two, reach, "-o", tmp_path / "a.bvh"],
        # the foot is found, the units warned of by the detection, then the set refused
        "apply --plant-feet": [
            "apply", CHAIN3, reach, "-o", tmp_path / "a.bvh", "--plant-feet", "--feet", "Shin"
        ],
        "validate": ["validate", reach, "--clip", two],
        "batch": ["batch", reach, two, "-o", tmp_path / "out"],
    }[command]  # fmt: skip


@pytest.mark.parametrize("command", ["apply", "apply --plant-feet", "validate", "batch"])
def test_a_refusal_comes_alone_after_the_warnings_on_the_way(tmp_path: Path, command: str):
    # Units detection on a 2- or 3-joint chain warns "too few to judge units" while the set binds;
    # the set is then refused (l_talocrural): the refusal alone, without that warning first.
    out = defmove(*_refusing(tmp_path, command))
    assert_clean_failure(out, 2, "constraints[0].effector: unknown joint 'l_talocrural'")
    said = [line for line in out.stderr.splitlines() if line.startswith("defmove: ")]
    if command == "batch":
        assert len(said) == 1 and said[0].startswith("defmove: failed: "), out.stderr
    else:
        assert said == [out.stderr.strip()] and said[0].startswith("defmove: error: "), out.stderr
    assert "too few" not in out.stderr, out.stderr


# On CHAIN3, a set in cm with a centre of mass, a target 500 m away and a goal in its effector's
# own frame: every warning about a set on a clip.
WARNS_ON_CHAIN3 = {
    "format": "defmove.constraints",
    "version": 2,
    "units": "cm",
    "constraints": [
        {"name": "balance", "effector": "centre_of_mass", "priority": 1,
         "constrain": {"plane": [0, 1, 0]}},
        {"name": "far", "effector": "Shin", "priority": 2, "goals": [
            {"kind": "position", "target": [0, 50000, 0], "timing": [0, 0, 0.1, 0.1]}]},
        {"name": "own", "effector": "Thigh", "priority": 3, "offset": [0, -10, 0], "goals": [
            {"kind": "position", "target": [5, 0, 0], "frame": "Thigh",
             "timing": [0, 0, 0.1, 0.1]}]},
    ],
}  # fmt: skip


def test_a_set_that_binds_gets_every_warning_in_order(tmp_path: Path):
    # On a 3-joint chain, a set in cm with a centre of mass, a target 500 m away and a goal in
    # its effector's own frame: the units guessed, the bone-length masses, the far target and
    # the own frame, in that order, by each command, once the set has bound.
    path = tmp_path / "warns.json"
    path.write_text(json.dumps(WARNS_ON_CHAIN3), encoding="utf-8")
    expected = [
        f"defmove: {CHAIN3}: 3 joints: too few to judge units, assumed metres",
        f"defmove: {CHAIN3}: the skeleton has no H-Anim joint for skullbase, l_shoulder, "
        "r_shoulder, l_elbow, r_elbow, l_hip, r_hip, l_knee, r_knee: the centre of mass cannot "
        "use the de Leva (1996) table, its masses are in proportion to bone length (give "
        '"masses" in the set to choose them)',
        f"defmove: {CHAIN3}: {path}: constraints[1].goals[0].target lies 22.4 times the "
        "figure's size beyond every point the figure reaches in the clip: was the set made for "
        'other units or another up axis? (the set: "units": "cm", no up axis recorded; the '
        "clip: m, y up)",
        f"defmove: {CHAIN3}: {path}: constraints[2].goals[0]: the goal is in the effector's own "
        "frame ('Thigh'), so it moves with the effector and can never be met; give \"world\" or "
        'another joint as its "frame"',
    ]
    runs = {
        "validate": defmove("validate", path, "--clip", CHAIN3),
        "apply": defmove("apply", CHAIN3, path, "-o", tmp_path / "a.bvh"),
        "batch": defmove("batch", path, CHAIN3, "-o", tmp_path / "out"),
    }
    for command, out in runs.items():
        assert out.returncode == 0, (command, out.stderr)
        said = [line for line in out.stderr.splitlines() if line.startswith("defmove: ")]
        if command == "batch":  # the own frame is the set's, said once per batch
            expected[-1] = expected[-1].replace(f"defmove: {CHAIN3}: ", "defmove: ")
        assert said == expected, (command, out.stderr)


def test_validate_without_a_clip_gives_none_of_the_warnings_about_a_set_on_a_clip(
    tmp_path: Path,
):
    # docs/cli.md: without --clip the set is checked alone. The set that warns four times on
    # CHAIN3, with a misspelt field: only the misspelling (a warning about the file) is said.
    doc = json.loads(json.dumps(WARNS_ON_CHAIN3))
    doc["constraints"][1]["goals"][0]["timimg"] = [0, 0, 1, 1]
    path = tmp_path / "warns.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    typo = (
        f"defmove: {path}: constraints[1].goals[0].timimg: unknown field, ignored "
        "(did you mean 'timing'?)"
    )
    alone = defmove("validate", path)
    assert alone.returncode == 0, alone.stderr
    assert alone.stdout == f"{path}: valid: 3 constraints on 3 priority levels\n"
    assert alone.stderr.splitlines() == [typo], alone.stderr
    on_clip = defmove("validate", path, "--clip", CHAIN3)  # the same set does warn on a clip
    assert on_clip.returncode == 0, on_clip.stderr
    said = on_clip.stderr.splitlines()
    assert said[0] == typo and len(said) == 5, on_clip.stderr
    for needle in ("too few to judge units", "bone length", "figure's size", "own frame"):
        assert sum(needle in line for line in said) == 1, (needle, on_clip.stderr)


def test_a_goal_in_its_effectors_own_frame_is_warned_of(tmp_path: Path):
    # The left elbow's target in the left elbow's own frame moves with the elbow: the report's
    # error stays at 186 on every frame of the plateau. Valid by the contract (exit 0), but said.
    doc = json.loads(DEMO_SET.read_text(encoding="utf-8"))
    doc["constraints"][2]["goals"][0]["frame"] = "l_elbow"
    own = tmp_path / "own.json"
    for command, lines in _lines_of_every_reader(tmp_path, doc, own, "own frame"):
        clip = "" if command == "batch" else f"{DEMO_CLIP}: "  # batch: once, of the set
        assert lines == [
            f"defmove: {clip}{own}: constraints[2].goals[0]: the goal is in the "
            "effector's own frame ('l_elbow'), so it moves with the effector and can never be "
            'met; give "world" or another joint as its "frame"'
        ], (command, lines)
    clean = defmove("apply", DEMO_CLIP, DEMO_SET, "-o", tmp_path / "b.bvh")
    assert clean.returncode == 0 and "own frame" not in clean.stderr, clean.stderr


def test_batch_warns_of_a_goal_in_its_effectors_own_frame_once(tmp_path: Path):
    # The goal moves with the effector on every clip: a property of the set, said once for the
    # batch (it was said once per clip), naming the set; what is the clip's stays per clip (the
    # far targets of the clips in metres and in CMU units), each before its clip's progress line.
    doc = json.loads(DEMO_SET.read_text(encoding="utf-8"))
    doc["constraints"][2]["goals"][0]["frame"] = "l_elbow"
    own = tmp_path / "own.json"
    own.write_text(json.dumps(doc), encoding="utf-8")
    metres = SHARED_BVH / "pfnn_hierarchy_meters_crlf.bvh"
    cmu = SHARED_BVH / "cmu_jumping_jacks_30fps.bvh"
    out = defmove("batch", own, DEMO_CLIP, metres, cmu, "-o", tmp_path / "out", "--jobs", "2")
    assert out.returncode == 0, out.stderr
    lines = out.stderr.splitlines()
    said = [line for line in lines if "own frame" in line]
    assert said == [
        f"defmove: {own}: constraints[2].goals[0]: the goal is in the effector's own frame "
        "('l_elbow'), so it moves with the effector and can never be met; give \"world\" or "
        'another joint as its "frame"'
    ], out.stderr
    for clip in (metres, cmu):
        far = [k for k, line in enumerate(lines) if line.startswith(f"defmove: {clip}: {own}: ")]
        assert len(far) == 1 and "figure's size" in lines[far[0]], out.stderr
        done = next(k for k, line in enumerate(lines) if line.endswith(f" {clip.name} ok"))
        between = lines[far[0] + 1 : done]  # only warnings: the clip's, or the set's first one
        assert far[0] < done and all(line.startswith("defmove: ") for line in between), lines


def test_a_set_far_off_a_clip_of_other_units_is_warned_of_once_per_clip(tmp_path: Path):
    # demo_constraints is in "clip" units, made on a clip in centimetres: on a clip in metres its
    # elbow target is 160 m up (the report's error about 180), on the Z-up clip in inches 4 m
    # sideways. Valid by the contract (exit 0, every clip written), but said once per clip.
    metres = SHARED_BVH / "pfnn_hierarchy_meters_crlf.bvh"
    zup = SHARED_BVH / "fair1_jumping_zup.bvh"
    clips = [metres, zup, DEMO_CLIP]
    out = defmove("batch", DEMO_SET, *clips, "-o", tmp_path / "out", "--reports", "--jobs", "2")
    assert out.returncode == 0, out.stderr
    far = sorted(line for line in out.stderr.splitlines() if "figure's size" in line)
    assert len(far) == 2, out.stderr
    for line, clip, units in zip(far, [zup, metres], ["in, z up", "m, y up"], strict=True):
        assert line.startswith(f"defmove: {clip}: {DEMO_SET}: constraints[2].goals[0].target lies")
        assert line.endswith(f'(the set: "units": "clip", no up axis recorded; the clip: {units})')
    assert all((tmp_path / "out" / c.name).exists() for c in clips)
    single = defmove("apply", metres, DEMO_SET, "-o", tmp_path / "a.bvh")
    assert single.returncode == 0 and single.stderr.count("figure's size") == 1, single.stderr


def test_batch_keeps_going_when_one_clip_fails(tmp_path: Path):
    broken = tmp_path / "broken.bvh"
    good = (SHARED_BVH / "simple_2joints.bvh").read_text().splitlines()
    broken.write_text("\n".join([*good[:-1], "1 2 3"]) + "\n")  # last row too short
    clips = [DEMO_CLIP, SHARED_BVH / "cmu_jumping_jacks_30fps.bvh", broken]
    out_dir = tmp_path / "out"
    out = defmove("batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "2")
    assert_clean_failure(out, 2, broken.name)
    written = sorted(p.name for p in out_dir.iterdir())
    assert written == ["cmu_jumping_jacks_30fps.bvh", "demo_dance.bvh"]
    assert "2 of 3 clips" in out.stderr
    assert read_bvh(out_dir / "demo_dance.bvh").n_frames == read_bvh(DEMO_CLIP).n_frames


# Runs batch with the set file replaced just before the workers start (an editor saving it,
# another job rewriting it): what the batch validated must be what every clip is edited with.
_SET_REPLACED_SCRIPT = """
import sys
from pathlib import Path
import solver.cli.commands as commands
from solver.cli.main import main

real_context = commands._pool_context
def replaced_then_context():
    Path(sys.argv[1]).write_text("{ not a set any more")
    return real_context()
commands._pool_context = replaced_then_context
sys.exit(main(sys.argv[2:]))
"""


def test_batch_edits_every_clip_with_the_set_it_read_once(tmp_path: Path):
    the_set = tmp_path / "set.json"
    the_set.write_bytes(DEMO_SET.read_bytes())
    clips = [DEMO_CLIP, SHARED_BVH / "cmu_jumping_jacks_30fps.bvh"]
    out_dir = tmp_path / "out"
    batch = ["batch", the_set, *clips, "-o", out_dir, "--jobs", "2"]
    out = run_python(_SET_REPLACED_SCRIPT, the_set, *batch)
    assert out.returncode == 0, out.stderr
    assert the_set.read_text() == "{ not a set any more"  # the replacement did happen
    expected = tmp_path / "expected.bvh"
    assert defmove("apply", DEMO_CLIP, DEMO_SET, "-o", expected).returncode == 0
    assert (out_dir / DEMO_CLIP.name).read_text() == expected.read_text()


# Runs batch with every parse of a set text counted, by the process that parsed it.
_PARSES_COUNTED_SCRIPT = """
import os
import sys
import solver.sets.io as io
from solver.cli.main import main

parent, real = os.getpid(), io.parse_constraint_set
def counted(text, path=None):
    with open(sys.argv[1], "a") as log:
        log.write("batch\\n" if os.getpid() == parent else f"worker {os.getpid()}\\n")
    return real(text, path)
io.parse_constraint_set = counted
sys.exit(main(sys.argv[2:]))
"""


def test_a_batch_worker_parses_the_set_once_for_all_its_clips(tmp_path: Path):
    # Three clips in one worker: the set batch read is parsed there once, not once per clip, and
    # every clip is edited as apply edits it.
    clips = []
    for name in ("a.bvh", "b.bvh", "c.bvh"):
        clips.append(tmp_path / name)
        clips[-1].write_bytes(DEMO_CLIP.read_bytes())
    parses, out_dir = tmp_path / "parses.txt", tmp_path / "out"
    batch = ["batch", DEMO_SET, *clips, "-o", out_dir, "--jobs", "1"]
    out = run_python(_PARSES_COUNTED_SCRIPT, parses, *batch)
    assert out.returncode == 0, out.stderr
    lines = parses.read_text().splitlines()
    assert lines[0] == "batch" and len(lines) == 2 and lines[1].startswith("worker "), lines
    expected = tmp_path / "expected.bvh"
    assert defmove("apply", DEMO_CLIP, DEMO_SET, "-o", expected).returncode == 0
    for clip in clips:
        assert (out_dir / clip.name).read_bytes() == expected.read_bytes(), clip.name


def test_batch_output_equals_apply(tmp_path: Path):
    clip = SHARED_BVH / "cmu_jumping_jacks_30fps.bvh"
    assert defmove("apply", clip, DEMO_SET, "-o", tmp_path / "a.bvh").returncode == 0
    out = defmove("batch", DEMO_SET, clip, "-o", tmp_path / "b")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "a.bvh").read_text() == (tmp_path / "b" / clip.name).read_text()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("frob",), "invalid choice: 'frob'"),
        (("apply", "clip.bvh"), "the following arguments are required"),
        (
            ("batch", "set.json", "clip.bvh", "-o", "out", "--jobs", "0"),
            "must be at least 1, got 0",
        ),
        (("batch", "set.json", "clip.bvh", "-o", "out", "-j", "-3"), "must be at least 1, got -3"),
        (("batch", "set.json", "clip.bvh", "-o", "out", "-j", "two"), "not a whole number: 'two'"),
    ],
)
def test_a_bad_command_line_is_one_line_and_exit_2(args: tuple[str, ...], needle: str):
    out = defmove(*args)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "--help)" in lines[0], out.stderr
