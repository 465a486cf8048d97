"""Hostile and huge input (issue 9): every limit refused with the usual message before the work,
strict numbers, linear time, finite outputs. Each case the issue's fuzz campaign found is here.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest

from solver import limits
from solver.cli.report import check_finite_clip, check_finite_result, dump_report
from solver.errors import BVHError, ConstraintSetError, InputError, NonFiniteOutputError
from solver.files.bvh import parse_bvh, read_bvh
from solver.sets.binding import bind_constraint_set
from solver.sets.io import load_constraint_set, parse_constraint_set
from tests.conftest import REPO, SHARED_BVH

DEMO = REPO / "resources" / "demo_dance.bvh"
SECONDS = 5.0  # "a few seconds" for a 10 MB input, with room for a loaded machine


ROT3 = "CHANNELS 3 Zrotation Xrotation Yrotation"


def bvh(
    joints: int = 2,
    frames: int = 2,
    channels: str = ROT3,
    frames_line: str | None = None,
    frame_time: str = "0.04",
    row: str | None = None,
) -> str:
    """A chain of `joints` joints, each with `channels`, and `frames` rows of zeros."""
    n_ch = int(channels.split()[1]) if channels.split()[1:] else 0
    lines = ["HIERARCHY"]
    for i in range(joints):
        lines += [f"{'ROOT' if i == 0 else 'JOINT'} j{i}", "{", "OFFSET 0 1 0", channels]
    lines += ["}"] * joints
    lines += ["MOTION", frames_line or f"Frames: {frames}", f"Frame Time: {frame_time}"]
    row = " ".join(["0"] * (n_ch * joints)) if row is None else row
    lines += [row] * frames
    return "\n".join(lines) + "\n"


def refused(text: str, *words: str, line: int | None = None) -> BVHError:
    with pytest.raises(BVHError) as info:
        parse_bvh(text, "clip.bvh")
    err = info.value
    assert str(err).startswith("clip.bvh: "), str(err)
    for w in words:
        assert w in str(err), str(err)
    if line is not None:
        assert err.line == line, str(err)
    assert len(str(err)) < 400, str(err)
    return err


def set_text(**fields) -> str:
    doc = {"format": "defmove.constraints", "version": 1, "constraints": [], **fields}
    return json.dumps(doc)


def goal_set(target=(0.0, 0.0, 0.0), **constraint) -> dict:
    c = {
        "name": "hand",
        "effector": "lHand",
        "priority": 1,
        "goals": [{"kind": "position", "target": list(target), "timing": [0, 0, 1, 1]}],
        **constraint,
    }
    return {"format": "defmove.constraints", "version": 1, "constraints": [c]}


def set_refused(text: str, where: str, *words: str) -> ConstraintSetError:
    with pytest.raises(ConstraintSetError) as info:
        parse_constraint_set(text, "set.json")
    err = info.value
    assert err.json_path == where, str(err)
    assert str(err).startswith("set.json: "), str(err)
    for w in words:
        assert w in str(err), str(err)
    assert len(str(err)) < 400, str(err)
    return err


def set_budget(text: str) -> float:
    """Seconds a set's parse may take: "a few seconds" (SECONDS), or on a machine shown to be
    loaded, 25 times what `json.loads` takes on the same text in the same moment. Parsing is one
    `json.loads` and one walk of the tree (4-11 times it, measured); a quadratic walk, the bug
    these tests guard against, takes hundreds of times it on 50,000 entries."""
    t0 = time.perf_counter()
    json.loads(text)
    return max(SECONDS, 25 * (time.perf_counter() - t0))


def timed(fn, *args):
    t0 = time.perf_counter()
    try:
        fn(*args)
    except InputError as exc:
        return time.perf_counter() - t0, exc
    return time.perf_counter() - t0, None


# ----------------------------------------------------------------------------- documented
def test_every_limit_is_documented():
    doc = (REPO / "docs" / "limits.md").read_text(encoding="utf-8")
    names = [n for n in vars(limits) if n.isupper()]
    assert len(names) >= 20
    missing = [n for n in names if f"`{n}`" not in doc]
    assert not missing, f"docs/limits.md does not name {missing}"


def test_the_readme_links_the_limits():
    assert "docs/limits.md" in (REPO / "README.md").read_text(encoding="utf-8")


# ----------------------------------------------------------------------------- BVH: integers
def test_a_frames_count_of_thousands_of_digits_is_refused_before_conversion():
    # Python's int() raised "Exceeds the limit (4300 digits) for integer string conversion".
    refused(bvh(frames_line="Frames: " + "9" * 5000), "'Frames:'", "2,000,000 frames", line=13)


def test_a_channels_count_of_thousands_of_digits_is_refused():
    text = bvh().replace("CHANNELS 3 Zrotation", "CHANNELS " + "3" * 5000 + " Zrotation", 1)
    refused(text, "CHANNELS count", "0 to 6 channels", line=5)
    refused(bvh().replace("CHANNELS 3", "CHANNELS 7", 1), "0 to 6 channels", line=5)


@pytest.mark.parametrize("frames", ["1000000000", "2000001"])
def test_a_zero_channel_clip_with_a_huge_frame_count_is_refused(frames):
    # Was "Maximum allowed dimension exceeded", or accepted and a MemoryError when written.
    text = bvh(frames=0, channels="CHANNELS 0", frames_line=f"Frames: {frames}")
    refused(text, "'Frames:'", "over", line=13)


def test_a_zero_channel_clip_within_the_frame_limit_reads():
    clip = parse_bvh(bvh(frames=0, channels="CHANNELS 0", frames_line="Frames: 100000"))
    assert clip.channels.shape == (100_000, 0)


def test_frames_times_joints_is_bounded_for_zero_channel_clips():
    text = bvh(joints=20, frames=0, channels="CHANNELS 0", frames_line="Frames: 1000001")
    refused(text, "frames × joints", "20 joints", line=103)


# ----------------------------------------------------------------------------- BVH: ASCII numbers
@pytest.mark.parametrize("digit", ["٣", "३", "３", "𝟙", "²"])
def test_non_ascii_digits_are_refused_everywhere(digit):
    # Python's int/float take Arabic-Indic, Devanagari, fullwidth... digits; BVH does not.
    refused(bvh(frames_line=f"Frames: {digit}"), "'Frames:' needs a whole number", line=13)
    refused(bvh().replace("Frame Time: 0.04", f"Frame Time: 0.0{digit}"), "needs a number", line=14)
    refused(bvh().replace("OFFSET 0 1 0", f"OFFSET 0 {digit} 0", 1), "not a number", line=4)
    refused(bvh(row="0 0 0 0 0 " + digit), "non-numeric motion value", line=15)
    text = bvh().replace("CHANNELS 3", f"CHANNELS {digit}", 1)
    refused(text, "CHANNELS needs a count", line=5)


@pytest.mark.parametrize(
    ("value", "words"),
    [
        ("1e999", "out of range"),
        ("1000000001", "the limit is ±1e+09"),
        ("-1e10", "the limit is ±1e+09"),
        ("nan", "non-finite"),
        ("inf", "non-finite"),
    ],
)
def test_motion_values_beyond_the_range_are_refused(value, words):
    refused(bvh(row=f"0 0 0 0 {value} 0"), words, line=15)


def test_a_long_value_is_shown_cut_in_the_message():
    # Found by scripts/fuzz: a 2,000-digit motion value was printed whole.
    err = refused(bvh(row="0 0 0 0 0 " + "9" * 2000), "out of range '99999", line=15)
    assert len(str(err)) < 200


def test_values_at_the_range_are_read():
    clip = parse_bvh(bvh(row="1e9 -1e9 999999999.5 5e-324 0 1e-400"))
    assert np.abs(clip.channels).max() == 1e9


@pytest.mark.parametrize(
    ("frame_time", "words"),
    [("0", "must be positive"), ("1e-9", "outside the limits"), ("7200", "outside the limits")],
)
def test_frame_time_within_its_range(frame_time, words):
    refused(bvh(frame_time=frame_time), words, line=14)


def test_offsets_beyond_the_range_are_refused():
    refused(bvh().replace("OFFSET 0 1 0", "OFFSET 0 1e300 0", 1), "out of range", line=4)
    long = "0." + "0" * 500 + "1"
    refused(bvh().replace("OFFSET 0 1 0", f"OFFSET 0 {long} 0", 1), "number too long", line=4)


# ----------------------------------------------------------------------------- BVH: structure
def test_a_deep_chain_reads_in_linear_time():
    seconds, err = timed(parse_bvh, bvh(joints=10_000, frames=1))
    assert err is None and seconds < SECONDS


def test_joints_deeper_than_the_limit_are_refused():
    text = bvh(joints=limits.MAX_DEPTH + 1, frames=1)
    refused(text, "nested deeper than the limit of 10,000", line=2 + 4 * limits.MAX_DEPTH)


def test_more_joints_than_the_limit_are_refused():
    roots = "".join(f"ROOT r{i}\n{{\nOFFSET 0 0 0\nCHANNELS 0\n}}\n" for i in range(10_001))
    text = f"HIERARCHY\n{roots}MOTION\nFrames: 1\nFrame Time: 0.1\n\n"
    refused(text, "more joints than the limit of 10,000", line=2 + 5 * 10_000)


def test_more_end_sites_than_the_limit_are_refused():
    sites = "End Site\n{\nOFFSET 0 1 0\n}\n" * 10_001
    text = f"HIERARCHY\nROOT a\n{{\nOFFSET 0 0 0\nCHANNELS 0\n{sites}}}\nMOTION\nFrames: 0\n"
    refused(text + "Frame Time: 0.1\n", "End Sites", "10,000", line=6 + 4 * 10_000)


def test_a_name_longer_than_the_limit_is_refused():
    text = bvh().replace("ROOT j0", "ROOT " + "n" * (limits.MAX_NAME_CHARS + 1))
    refused(text, "joint name of 10,001 characters", "limit is 10,000", line=2)


def test_rows_beyond_frames_times_channels_are_refused_at_their_line(monkeypatch):
    monkeypatch.setattr(limits, "MAX_VALUES", 6 * 10)  # 10 rows of 6 channels
    refused(bvh(frames=11), "frames × channels", line=15 + 10)
    assert parse_bvh(bvh(frames=10)).n_frames == 10


def test_a_motion_row_too_long_is_refused_without_reading_it():
    text = bvh(row="0 0 0 0 0 " + "0" * 5_000_000)
    seconds, err = timed(parse_bvh, text)
    assert isinstance(err, BVHError) and err.line == 15 and "motion row of" in str(err)
    assert seconds < SECONDS


def test_a_file_over_the_size_limit_is_refused_before_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_BVH_BYTES", 1000)
    path = tmp_path / "big.bvh"
    path.write_text(bvh(frames=200))
    with pytest.raises(BVHError, match="file too large") as info:
        read_bvh(path)
    assert info.value.path == str(path) and "1,000 bytes" in str(info.value)


@pytest.mark.parametrize(
    "make",
    [
        lambda: "HIERARCHY\nROOT a\n" + "{ " * 5_000_000,  # a 10 MB hierarchy line of braces
        lambda: "HIERARCHY\n" + "ROOT a\n{\n" * 1_000_000,  # ROOT inside ROOT, 10 MB
        lambda: bvh(row="0 0 0 0 0 0") + "0 0 0 0 0 x\n" * 800_000,  # bad value at the end
        lambda: bvh() + "0 0 0 0 0 0 0\n" * 700_000,  # a long row after 10 MB
        lambda: bvh() + "\n" * 10_000_000,  # 10 MB of blank lines: read
        lambda: "HIERARCHY\n" + "OFFSET 1 2 3\n" * 800_000,
        # Blank hierarchy lines were read one by one (15 MB of them: 7.8 s); then a valid clip.
        lambda: "HIERARCHY\n" + "\n" * 12_000_000 + bvh().removeprefix("HIERARCHY\n"),
        lambda: "HIERARCHY\n" + " \t \r\n" * 2_500_000 + bvh().removeprefix("HIERARCHY\n"),
    ],
)
def test_ten_megabytes_of_bad_bvh_are_refused_within_seconds(make):
    text = make()
    assert len(text) >= 9_000_000
    seconds, _err = timed(parse_bvh, text, "clip.bvh")
    assert seconds < SECONDS


def test_a_100000_frame_capture_and_a_500_joint_rig_read():
    lines = (SHARED_BVH / "simple_2joints.bvh").read_text().splitlines()
    cut = next(i for i, line in enumerate(lines) if line.startswith("Frame Time"))
    rows = lines[cut + 1 : cut + 3]
    long = "\n".join([*lines[: cut + 1], *(rows * 50_000)]) + "\n"
    assert parse_bvh(long).n_frames == 100_000
    rig = bvh(joints=500, frames=50)
    clip = parse_bvh(rig)
    assert clip.skeleton.n_joints == 500 and clip.channels.shape == (50, 1500)


def test_a_100000_frame_clip_reads_within_a_small_multiple_of_its_channel_array(tmp_path):
    import tracemalloc

    text = bvh(joints=8, frames=100_000, row=" ".join(["12.3456"] * 24))
    path = tmp_path / "long.bvh"
    path.write_text(text)
    tracemalloc.start()
    clip = read_bvh(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    array = clip.channels.nbytes
    assert clip.channels.shape == (100_000, 24)
    # The file's bytes, the array and the Clip's copy of it, and the 4 MB chunk's temporaries.
    assert peak < len(text) + 2 * array + 32 * 2**20, (peak, len(text), array)


# ----------------------------------------------------------------------------- sets: integers
def test_an_integer_of_thousands_of_digits_in_a_set_is_refused_at_its_path():
    doc = goal_set()
    text = json.dumps(doc).replace("[0.0, 0.0, 0.0]", "[0, " + "9" * 5000 + ", 0]")
    set_refused(text, "constraints[0].goals[0].target[1]", "too large", "5,000 characters")
    text = json.dumps(doc).replace('"priority": 1', '"priority": ' + "1" * 5000)
    set_refused(text, "constraints[0].priority", "too large")


@pytest.mark.parametrize(
    ("field", "value"),
    [("recruit", "1e+300"), ("recruit", "2.0"), ("priority", "1.0"), ("priority", "1E2")],
)
def test_integers_are_json_integers(field, value):
    text = json.dumps(goal_set(**{field: 1})).replace(f'"{field}": 1', f'"{field}": {value}')
    set_refused(text, f"constraints[0].{field}", "JSON integer")


def test_version_1_0_is_refused():
    set_refused(set_text(version=1.0), "version", "JSON integer 1")


def test_integer_fields_up_to_2_to_the_53():
    parse_constraint_set(json.dumps(goal_set(priority=2**53, recruit=2**53)))
    set_refused(json.dumps(goal_set(priority=2**53 + 1)), "constraints[0].priority", "2^53")


# ----------------------------------------------------------------------------- sets: strings
def test_a_lone_surrogate_is_refused_where_it_is():
    text = json.dumps(goal_set()).replace('"hand"', '"\\ud800"')
    set_refused(text, "constraints[0].name", "lone surrogate")
    text = set_text(x_note={"\\udfffkey": 1}).replace("\\\\udfff", "\\udfff")
    set_refused(text, 'x_note["\\udfffkey"]', "lone surrogate")
    # A pair is one character and fine.
    parse_constraint_set(json.dumps(goal_set()).replace('"hand"', '"\\ud83d\\ude00"'))


def test_a_string_over_the_limit_is_refused():
    set_refused(set_text(x_note="a" * 70_000), "x_note", "65,536")


# ----------------------------------------------------------------------------- sets: sizes
def test_nesting_deeper_than_the_limit_is_refused_with_its_place():
    set_refused(set_text(x=json.loads("[" * 70 + "]" * 70)), "x" + "[0]" * 63, "64 levels")
    with pytest.raises(ConstraintSetError, match="line 1, column") as info:
        parse_constraint_set('{"x": ' + "[" * 100_000 + "]" * 100_000 + "}", "set.json")
    assert "64 levels" in str(info.value)


def test_an_array_over_the_limit_is_refused():
    set_refused(set_text(x=[1] * 100_001), "x", "100,001 items", "100,000")


def test_a_recruit_list_over_the_limit_is_refused():
    doc = goal_set(recruit=[f"j{i}" for i in range(1001)] + [1])
    set_refused(json.dumps(doc), "constraints[0].recruit", "1,002 joint names", "1,000")


def test_more_constraints_than_the_limit_are_refused():
    # Found by scripts/fuzz: 100,000 constraints (within the array limit) kept a solve in its
    # kernel for over 10 minutes on 40 frames.
    c = goal_set()["constraints"][0]
    doc = goal_set()
    doc["constraints"] = [dict(c, name=f"c{i}") for i in range(limits.MAX_CONSTRAINTS + 1)]
    set_refused(json.dumps(doc), "constraints", "1,001 constraints", "1,000")
    doc["constraints"] = doc["constraints"][:-1]
    parse_constraint_set(json.dumps(doc), "set.json")


def test_a_file_over_the_size_limit_is_refused(tmp_path):
    path = tmp_path / "big.json"
    path.write_text(set_text(x="a" * (limits.MAX_JSON_BYTES + 10)))
    with pytest.raises(ConstraintSetError, match="file too large") as info:
        load_constraint_set(path)
    assert info.value.path == str(path)


def _limits_doc(n: int, channel: str = "Xrotation") -> str:
    return set_text(joint_limits={f"unknown{i}": {channel: [-1, 1]} for i in range(n)})


def test_50000_joint_limits_validate_in_linear_time():
    # `defmove validate` took 48 s on 50,000 unknown joints; the error order was quadratic.
    text = _limits_doc(50_000, "Qrotation")
    seconds, err = timed(parse_constraint_set, text, "set.json")
    assert isinstance(err, ConstraintSetError) and seconds < set_budget(text)
    assert err.json_path == "joint_limits.unknown0.Qrotation"
    text = _limits_doc(50_000)
    seconds, err = timed(parse_constraint_set, text, "set.json")
    assert err is None and seconds < set_budget(text)
    cset = parse_constraint_set(text, "set.json")
    seconds, err = timed(bind_constraint_set, cset, read_bvh(DEMO))
    assert isinstance(err, ConstraintSetError) and seconds < set_budget(text)
    assert err.json_path == "joint_limits.unknown0" and "unknown joint" in str(err)


@pytest.mark.parametrize("bad", ["end", "middle", "none"])
def test_a_10_megabyte_set_is_handled_within_seconds(bad):
    target = [1.2345678901234, 2.2345678901234, 3.2345678901234]
    goal = {"kind": "position", "target": target, "frame": "world", "timing": [0, 0, 1, 1]}
    goals = [goal] * 99_999  # with the set's own goal, the most an array may hold
    where = {"end": 99_998, "middle": 50_000}.get(bad)
    if where is not None:
        goals = [*goals[:where], dict(goal, timing=[0, 1, "x", 2]), *goals[where + 1 :]]
    text = json.dumps(goal_set(), separators=(",", ":"))
    text = text.replace('"goals":[', '"goals":[' + ",".join(map(json.dumps, goals)) + ",", 1)
    assert len(text) > 9_000_000
    seconds, err = timed(parse_constraint_set, text, "set.json")
    assert seconds < set_budget(text)
    if where is None:
        assert err is None
    else:
        assert isinstance(err, ConstraintSetError)
        assert err.json_path == f"constraints[0].goals[{where}].timing[2]"


def test_a_large_set_is_saved_as_a_file_that_reads_back(tmp_path):
    # Found by scripts/fuzz: an 8.8 MB set was pretty-printed to 20 MB, over the read limit.
    from solver.sets.io import dump_constraint_set, save_constraint_set

    goal = {"kind": "position", "target": [1.5, 2.5, 3.5], "frame": "world", "timing": [0, 0, 1, 1]}
    doc = goal_set()
    doc["constraints"] = [
        dict(doc["constraints"][0], name=f"c{i}", goals=[goal] * 1000) for i in range(120)
    ]
    cset = parse_constraint_set(json.dumps(doc, separators=(",", ":")), "set.json")
    text = dump_constraint_set(cset)
    assert len(text.encode()) <= limits.MAX_JSON_BYTES and text.count("\n") == 1
    save_constraint_set(cset, tmp_path / "big.json")
    assert load_constraint_set(tmp_path / "big.json") == cset
    small = parse_constraint_set(json.dumps(goal_set()), "set.json")
    assert dump_constraint_set(small).count("\n") > 10  # small sets stay pretty


# ----------------------------------------------------------------------------- sets: ranges
def test_numbers_near_the_double_limit_are_refused_at_their_path():
    # A set with targets near 1e308 was solved and its report held Infinity.
    set_refused(json.dumps(goal_set(target=(1e308, 0, 0))), "constraints[0].goals[0].target[0]",
                "out of range", "±1e+09")  # fmt: skip
    doc = goal_set()
    doc["constraints"][0]["goals"][0]["timing"] = [0, 0, 1e300, 1e300]
    set_refused(json.dumps(doc), "constraints[0].goals[0].timing[2]", "times (seconds)")
    doc = set_text(joint_limits={"lHand": {"Xrotation": [-1e12, 0]}})
    set_refused(doc, "joint_limits.lHand.Xrotation[0]", "degrees")


def test_a_target_a_million_figure_sizes_away_is_refused_not_solved():
    clip = read_bvh(DEMO)
    far = 1e6 * 170.0  # the demo figure is about 170 units tall: within ±1e9, but far away
    cset = parse_constraint_set(json.dumps(goal_set(target=(0, far, 0))), "set.json")
    with pytest.raises(ConstraintSetError) as info:
        bind_constraint_set(cset, clip)
    assert info.value.json_path == "constraints[0].goals[0].target[1]"
    assert "times the clip's reach" in str(info.value)
    near = parse_constraint_set(json.dumps(goal_set(target=(0, 300.0, 0))), "set.json")
    bind_constraint_set(near, clip)


def test_lengths_in_other_units_are_bounded_in_clip_units():
    clip = read_bvh(DEMO)
    doc = goal_set(target=(0, 5e4, 0))
    doc["units"] = "m"  # 5e4 m = 5e6 cm in this clip: over 1000 reaches
    cset = parse_constraint_set(json.dumps(doc), "set.json")
    with pytest.raises(ConstraintSetError, match="clip's reach"):
        bind_constraint_set(cset, clip, clip_units="cm")


# ----------------------------------------------------------------------------- outputs
class _Result:
    def __init__(self, clip, errors):
        self.clip, self.errors = clip, errors


def test_a_non_finite_solve_is_refused_naming_frame_and_channel():
    clip = parse_bvh(bvh(frames=3))
    channels = clip.channels.copy()
    channels[2, 4] = np.nan
    bad = clip.with_channels(channels)
    with pytest.raises(NonFiniteOutputError) as info:
        check_finite_clip(bad, "clip.bvh", "set.json")
    assert isinstance(info.value, InputError)
    assert str(info.value).startswith("clip.bvh: frame 2: ") and "j1.Xrotation" in str(info.value)
    errors = np.zeros((3, 2))
    errors[1, 1] = np.inf
    with pytest.raises(NonFiniteOutputError, match="constraint 1"):
        check_finite_result(_Result(clip, errors), "clip.bvh", "set.json")
    check_finite_result(_Result(clip, np.zeros((3, 2))))


def test_a_report_is_strict_json_or_refused_at_its_path():
    report = {"frames": 2, "constraints": [{"name": "a", "error": [0.0, float("nan")]}]}
    with pytest.raises(NonFiniteOutputError) as info:
        dump_report(report, "report.json")
    assert info.value.where == "constraints[0].error[1]"
    assert str(info.value).startswith("report.json: constraints[0].error[1]: ")
    text = dump_report({"frames": 2, "x": [1.0, 2.5], "y": None})
    assert json.loads(text) == {"frames": 2, "x": [1.0, 2.5], "y": None}
    assert not re.search(r"NaN|Infinity", text)


def test_the_command_line_refuses_a_far_target_with_exit_2_and_writes_nothing(tmp_path: Path):
    import subprocess
    import sys

    doc = goal_set(target=(0, 1.7e8, 0))
    set_path = tmp_path / "far.json"
    set_path.write_text(json.dumps(doc))
    out = tmp_path / "out.bvh"
    run = subprocess.run(
        [sys.executable, "-m", "solver.cli", "apply", str(DEMO), str(set_path), "-o", str(out),
         "--report", str(tmp_path / "r.json")],
        capture_output=True, text=True, cwd=REPO, timeout=300,
    )  # fmt: skip
    assert run.returncode == 2, run.stderr
    assert "constraints[0].goals[0].target[1]" in run.stderr and "reach" in run.stderr
    assert "Traceback" not in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["far.json"]
