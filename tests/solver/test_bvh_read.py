"""BVH reader: every shared file read right, held against SOURCES.md and a naive re-parse."""

from __future__ import annotations

import hashlib
import logging
import os
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from solver.errors import BVHError
from solver.files.bvh import parse_bvh, read_bvh
from tests.conftest import SHARED_BVH, TEST_DATA, shared_bvh_files

SHARED = shared_bvh_files()


def _sources_table() -> dict[str, tuple[int, int, str]]:
    """File -> (joints, frames, frame time) as the independent `bvhio` parser reported them."""
    table = {}
    for line in (SHARED_BVH / "SOURCES.md").read_text(encoding="utf-8").splitlines():
        m = re.match(r"\| `([^`]+\.bvh)`", line)
        if m:
            last = [c.strip() for c in line.strip().strip("|").split("|")][-1]
            joints, frames, frame_time = (v.strip() for v in last.split("/"))
            table[m.group(1)] = (int(joints), int(frames), frame_time)
    return table


SOURCES = _sources_table()


def _naive_motion(path: Path) -> tuple[str, np.ndarray]:
    """Frame time text and (F, C) values by the plainest possible reading, one float at a time."""
    lines = path.read_bytes().decode("utf-8").splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frame time"))
    frame_time = lines[k].split(":", 1)[1].strip()
    rows = [[float(v) for v in line.split()] for line in lines[k + 1 :] if line.strip()]
    return frame_time, np.array(rows)


def test_sources_table_covers_every_shared_file():
    assert sorted(SOURCES) == sorted(p.name for p in SHARED)


@pytest.mark.parametrize("path", SHARED, ids=lambda p: p.name)
def test_shared_file_matches_independent_parsers(path: Path):
    clip = read_bvh(path)
    joints, frames, frame_time = SOURCES[path.name]
    assert clip.skeleton.n_joints == joints
    assert clip.n_frames == frames
    assert float(clip.frame_time_text) == float(frame_time)
    assert clip.warnings == ()
    assert clip.source == str(path)


@pytest.mark.parametrize("path", SHARED, ids=lambda p: p.name)
def test_shared_file_values_and_structure_match_the_text(path: Path):
    clip = read_bvh(path)
    text = path.read_bytes().decode("utf-8")
    frame_time, values = _naive_motion(path)
    assert clip.frame_time_text == frame_time  # exactly as written, e.g. ".0083333"
    assert clip.frame_time == float(frame_time)
    assert np.array_equal(clip.channels, values.reshape(clip.n_frames, -1))
    names = re.findall(r"^\s*(?:ROOT|JOINT)[ \t]+(.+?)\s*$", text, flags=re.MULTILINE)
    assert list(clip.skeleton.names) == names
    n_sites = len(re.findall(r"^\s*end\s+site\s*$", text, flags=re.MULTILINE | re.IGNORECASE))
    assert sum(len(j.end_sites) for j in clip.skeleton.joints) == n_sites
    counts = [int(n) for n in re.findall(r"CHANNELS\s+(\d+)", text)]
    assert [len(j.channels) for j in clip.skeleton.joints] == counts


def _orders(name: str) -> Counter:
    return Counter(read_bvh(SHARED_BVH / name).skeleton.rotation_order)


def test_mixed_rotation_orders_per_joint():
    assert _orders("cmu_131_03_hop_meters.bvh") == Counter({"ZYX": 19, "ZXY": 12})  # root ZYX
    pirouette = read_bvh(SHARED_BVH / "cmu_05_11_dance_pirouette.bvh").skeleton
    assert pirouette.rotation_order[0] == "ZYX"
    assert set(pirouette.rotation_order[1:]) == {"ZXY"}
    assert _orders("fair1_jumping_zup.bvh")["YXZ"] == 2
    assert _orders("pybvh_test2_yxz_crlf.bvh") == Counter({"YXZ": 23})


def test_six_channels_on_every_joint_bandai():
    sk = read_bvh(SHARED_BVH / "bandai_walk_normal_001.bvh").skeleton
    assert (sk.position_columns >= 0).all()
    assert sk.joints[1].channels == (
        "Xposition",
        "Yposition",
        "Zposition",
        "Zrotation",
        "Xrotation",
        "Yrotation",
    )


def test_end_joints_are_joints_and_empty_leaf_joint():
    geno = read_bvh(SHARED_BVH / "geno_lafan1_resolved_bind_fingers.bvh").skeleton
    head_end = geno.index("HeadEnd")
    assert len(geno.joints[head_end].end_sites) == 1
    simple = read_bvh(SHARED_BVH / "simple_2joints.bvh").skeleton
    assert simple.names == ("Base", "End") and simple.joints[1].end_sites == ((0.0, 0.0, 30.0),)
    sinus = read_bvh(SHARED_BVH / "sinusoidal_4joints_60fps.bvh").skeleton
    assert sinus.joints[3].name == "child3" and sinus.joints[3].end_sites == ()
    assert sinus.children(3) == ()


def test_quirks_file():
    """Hand-written: odd names, any-case End Site, glued brace, mixed CRLF/CR/LF, no last EOL."""
    clip = read_bvh(TEST_DATA / "quirks.bvh")
    sk = clip.skeleton
    assert sk.names == (
        "mixamorig:Hips",
        "Bip01 L UpperArm",
        "jnt.01 Épaule",
        "Hand_End",
        "HeadEnd",
        "Empty Leaf",
    )
    assert list(sk.parents) == [-1, 0, 1, 2, 0, 0]
    assert sk.joints[0].offset == (0.5, 100.25, -3.0)
    # rotations listed before positions, on the root and on a non-root joint
    assert sk.joints[1].channels[:3] == ("Xrotation", "Yrotation", "Zrotation")
    assert list(sk.position_columns[1]) == [9, 10, 11]
    assert sk.rotation_order == ("ZXY", "XYZ", "YXZ", "", "ZYX", "")
    assert sk.joints[3].end_sites == ((4.0, 0.0, 0.0),)  # "End site"
    assert sk.joints[4].end_sites == ((0.0, 15.0, 0.0),)  # "end SITE"
    assert sk.joints[5].offset == (0.0, 0.0, 0.0) and sk.joints[5].channels == ()
    assert any("Empty Leaf" in w for w in clip.warnings)
    assert clip.frame_time_text == "0.0417083750417"
    assert clip.n_frames == 2  # the last row has no newline
    assert clip.channels[1, 0] == -1.5 and clip.channels[1, -1] == 10.0
    assert clip.decimals == 3


def test_latin1_file_reads_like_its_utf8_twin():
    a = read_bvh(TEST_DATA / "quirks.bvh")
    b = read_bvh(TEST_DATA / "quirks_latin1.bvh")
    assert a.skeleton.names == b.skeleton.names
    assert np.array_equal(a.channels, b.channels)


def test_a_legacy_name_leaves_the_other_names_as_written(tmp_path: Path):
    """One name in latin-1 (an old exporter's code page) and one in UTF-8 in the same file: each
    reads as written (the whole hierarchy read as latin-1 turned the UTF-8 name into mojibake),
    and both are written back in UTF-8."""
    from solver.files.bvh import write_bvh

    text = (
        "HIERARCHY\nROOT Caf\xe9\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xrotation Yrotation Zrotation\n"
        "\tJOINT \u0415\u043d\u0434\u043e\n\t{\n\t\tOFFSET 0 1 0\n"
        "\t\tCHANNELS 3 Xrotation Yrotation Zrotation\n"
        "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 1 0\n\t\t}\n\t}\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0 0 0 0\n"
    )
    legacy, utf8 = text.split("\tJOINT")
    path = tmp_path / "mixed.bvh"
    path.write_bytes(legacy.encode("latin-1") + ("\tJOINT" + utf8).encode("utf-8"))
    clip = read_bvh(path)
    assert clip.skeleton.names == ("Caf\xe9", "\u0415\u043d\u0434\u043e")
    out = tmp_path / "out.bvh"
    write_bvh(clip, out)
    written = out.read_bytes()
    assert "ROOT Caf\xe9".encode() in written and "\u0415\u043d\u0434\u043e".encode() in written


def test_error_lines_count_crlf_cr_and_lf_alike():
    text = (TEST_DATA / "quirks.bvh").read_bytes().decode("utf-8")
    bad = text[: text.rindex("10")] + "1O"  # letter O in the last value of the last row
    with pytest.raises(BVHError) as e:
        parse_bvh(bad, "q.bvh")
    assert e.value.line == 41
    assert "'1O'" in str(e.value)


def test_frames_count_disagreeing_with_rows_warns_and_logs(caplog):
    with caplog.at_level(logging.WARNING, logger="solver"):
        clip = read_bvh(TEST_DATA / "frames_mismatch.bvh")
    assert clip.n_frames == 3
    assert clip.warnings == ("Frames: says 5 but 3 rows were read",)
    assert "Frames: says 5 but 3 rows were read" in caplog.text
    assert "frames_mismatch.bvh" in caplog.text


def test_more_rows_than_frames_says_reads_them_all():
    text = (TEST_DATA / "chain3.bvh").read_text().replace("Frames: 3", "Frames: 1")
    clip = parse_bvh(text)
    assert clip.n_frames == 3
    assert clip.warnings == ("Frames: says 1 but 3 rows were read",)


def test_zero_frames():
    clip = read_bvh(TEST_DATA / "zero_frames.bvh")
    assert clip.channels.shape == (0, 6)
    assert clip.frame_time_text == "0.0083333"
    assert clip.warnings == ()


def test_two_roots():
    clip = read_bvh(TEST_DATA / "two_roots.bvh")
    assert clip.skeleton.roots == (0, 2)
    assert clip.skeleton.joints[2].offset == (1.0, 2.0, 3.0)
    assert list(clip.channels[1, 9:]) == [2.0, 3.0, 4.0]


def test_decimals_is_the_printed_precision():
    assert read_bvh(TEST_DATA / "chain3.bvh").decimals == 2
    assert read_bvh(TEST_DATA / "two_roots.bvh").decimals == 0
    assert read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh").decimals == 4
    assert read_bvh(SHARED_BVH / "frame_time_23976fps_2joints.bvh").decimals == 6
    # exponent notation: no fixed precision, the writer uses the shortest exact text
    clip = read_bvh(TEST_DATA / "exponent_values.bvh")
    assert clip.decimals is None
    assert clip.channels[0, 0] == 1e-09 and clip.channels[0, 2] == -325.0
    assert clip.frame_time_text == "1E-2" and clip.skeleton.joints[0].end_sites == ((0, 10, 0),)


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("Frames: 3", "frames:\t3"),
        ("Frames: 3", "Frames:3"),
        ("Frame Time: 0.0333333", "FRAME TIME:\t.0333333  "),
        ("End Site\n\t\t\t{", "End Site {"),
        ("End Site", "end site"),
        ("JOINT Shin\n\t\t{", "JOINT Shin {"),
        ("Frames: 3\nFrame Time: 0.0333333", "Frame Time: 0.0333333\n\nFrames: 3"),
        ("\n", "\r\n"),
        ("\n", "\r"),
        ("\t", "    "),
    ],
)
def test_header_and_layout_variants(old: str, new: str):
    base = (TEST_DATA / "chain3.bvh").read_text()
    text = base.replace(old, new)
    assert text != base
    clip = parse_bvh(text)
    reference = parse_bvh(base)
    assert clip.skeleton.names == reference.skeleton.names
    assert clip.skeleton.joints == reference.skeleton.joints
    assert np.array_equal(clip.channels, reference.channels)
    assert clip.frame_time == reference.frame_time


def test_read_never_modifies_the_input(tmp_path):
    src = tmp_path / "in.bvh"
    src.write_bytes((TEST_DATA / "quirks.bvh").read_bytes())
    os.chmod(src, 0o444)
    before = hashlib.sha256(src.read_bytes()).hexdigest(), src.stat().st_mtime_ns
    read_bvh(src)
    after = hashlib.sha256(src.read_bytes()).hexdigest(), src.stat().st_mtime_ns
    assert before == after
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.bvh"]


def test_missing_file_is_a_bvh_error(tmp_path):
    with pytest.raises(BVHError, match="cannot read file") as e:
        read_bvh(tmp_path / "nope.bvh")
    assert e.value.path == str(tmp_path / "nope.bvh")


def test_bundled_demo_clip_is_the_cmu_pirouette_with_its_credit():
    from defmove_resources import resource_path

    demo = resource_path("demo_dance.bvh")
    assert demo.read_bytes() == (SHARED_BVH / "cmu_05_11_dance_pirouette.bvh").read_bytes()
    credits = resource_path("CREDITS.md").read_text(encoding="utf-8")
    assert "The data used in this project was obtained from mocap.cs.cmu.edu." in credits
    assert "The database was created with funding from NSF EIA-0196217." in " ".join(
        credits.split()
    )
    clip = read_bvh(demo)
    assert (clip.skeleton.n_joints, clip.n_frames) == (43, 592)


def test_no_channels_at_all_takes_the_frame_count_from_the_header():
    text = "HIERARCHY\nROOT Prop\n{\n\tOFFSET 1 2 3\n\tCHANNELS 0\n}\n"
    text += "MOTION\nFrames: 3\nFrame Time: 0.1\n"
    clip = parse_bvh(text + "\n\n\n")
    assert clip.channels.shape == (3, 0) and clip.warnings == ()
    assert parse_bvh(text).n_frames == 3
    with pytest.raises(BVHError, match="long motion row: 1 values, expected 0") as e:
        parse_bvh(text + "\n5\n")
    assert e.value.line == 11
