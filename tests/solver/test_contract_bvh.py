"""Acceptance tests of the BVH reader and writer against the way other exporters write files.

Each shared real file is rewritten the way another tool might write it (keywords in another case,
``End site``, lone CR line endings, a UTF-8 BOM, blank lines, odd spacing around ``Frame Time:``,
tabs, trailing blanks, no final newline): it must read as the very same clip and still round-trip
exactly. Small hand-written files cover the shapes real files take (0 frames, 0 to 6 channels,
position-only joints, rotations before positions, very long names, many roots, deep chains).
Anything invalid must be a `BVHError` naming the file and the line, and nothing else.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from solver.clip import Clip
from solver.errors import BVHError
from solver.files.bvh import format_bvh, parse_bvh, read_bvh
from solver.skeleton import CHANNEL_NAMES
from tests.conftest import TEST_DATA, shared_bvh_files
from tests.solver.clip_asserts import assert_same_clip

FILE = "clips/take 1.bvh"
KEYWORDS = r"\b(HIERARCHY|ROOT|JOINT|OFFSET|CHANNELS|End Site|MOTION|Frames|Frame Time)\b"


def _frame_time_spacing(text: str) -> str:
    return re.sub(r"Frame Time:[ \t]*", "Frame Time :  \t", text, flags=re.I)


def _frames_tight(text: str) -> str:
    text = re.sub(r"Frames:[ \t]*", "Frames:", text, flags=re.I)
    return re.sub(r"Frame Time:[ \t]*", "Frame Time:", text, flags=re.I)


MUTATIONS: dict[str, Callable[[str], str]] = {
    "lower_keywords": lambda t: re.sub(KEYWORDS, lambda m: m.group(0).lower(), t),
    "upper_keywords": lambda t: re.sub(KEYWORDS, lambda m: m.group(0).upper(), t),
    "End_site": lambda t: re.sub(r"End Site", "End site", t, flags=re.I),
    "cr_only": lambda t: t.replace("\r\n", "\n").replace("\n", "\r"),
    "crlf": lambda t: t.replace("\r\n", "\n").replace("\n", "\r\n"),
    "mixed_endings": lambda t: "".join(
        line + ("\r\n", "\n", "\r")[i % 3] for i, line in enumerate(t.splitlines())
    ),
    "bom": lambda t: "\ufeff" + t,
    "blank_lines": lambda t: t.replace("\n", "\n\n"),
    "frame_time_spacing": _frame_time_spacing,
    "frames_tight": _frames_tight,
    "tabs_for_spaces": lambda t: t.replace(" ", "\t"),
    "trailing_blanks": lambda t: t.replace("\n", " \t \n"),
    "no_final_newline": lambda t: t.rstrip(),
    "leading_blank_lines": lambda t: "\n \n\t\n" + t,
    "indent_with_spaces": lambda t: "\n".join("    " + line.strip() for line in t.splitlines()),
}


def round_trips(clip: Clip) -> None:
    text = format_bvh(clip)
    again = parse_bvh(text, FILE)
    assert_same_clip(clip, again)
    assert format_bvh(again) == text


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_every_exporter_style_reads_as_the_same_clip(path: Path):
    raw = path.read_bytes().decode("utf-8")
    original = parse_bvh(raw, str(path))
    for name, mutate in MUTATIONS.items():
        text = mutate(raw)
        assert text != raw or name in ("crlf", "End_site", "upper_keywords", "no_final_newline")
        try:
            clip = parse_bvh(text, FILE)
        except BVHError as exc:  # pragma: no cover - the failure message says which style
            pytest.fail(f"{name}: {exc}")
        assert_same_clip(original, clip)
    round_trips(original)  # the styles all read as `original`: one round trip covers them


@pytest.mark.parametrize("path", shared_bvh_files(), ids=lambda p: p.name)
def test_read_never_modifies_the_file_and_writing_keeps_the_printed_values(path: Path):
    before = path.read_bytes()
    clip = read_bvh(path)
    assert path.read_bytes() == before
    # Every value as printed in the source reads back equal from the written text.
    written = parse_bvh(format_bvh(clip))
    assert np.array_equal(written.channels, clip.channels)
    body = re.split(r"^[ \t]*Frame\s*Time\s*:.*$", before.decode(), flags=re.M | re.I)[1]
    values = np.array(body.split(), dtype=float).reshape(clip.n_frames, -1)
    assert np.array_equal(values, written.channels)


# ----------------------------------------------------------------------------- shapes
def bvh(hierarchy: str, rows: list[str], frames: int | None = None, ft: str = "0.04") -> str:
    n = len(rows) if frames is None else frames
    motion = "".join(r + "\n" for r in rows)
    return f"HIERARCHY\n{hierarchy}MOTION\nFrames: {n}\nFrame Time: {ft}\n{motion}"


def joint(kind: str, name: str, channels: list[str], inner: str = "", offset="1 2 3") -> str:
    chans = f"CHANNELS {len(channels)} {' '.join(channels)}".rstrip()
    return f"{kind} {name}\n{{\nOFFSET {offset}\n{chans}\n{inner}}}\n"


@pytest.mark.parametrize("count", range(7))
def test_zero_to_six_channels_in_any_order(count: int):
    rng = np.random.default_rng(count)
    channels = [CHANNEL_NAMES[i] for i in rng.permutation(6)[:count]]
    child = joint("JOINT", "Child", list(reversed(channels)), "End Site\n{\nOFFSET 0 1 0\n}\n")
    text = bvh(joint("ROOT", "Hips", channels, child), ["1.5 " * (2 * count)] * 3)
    clip = parse_bvh(text, FILE)
    assert [j.channels for j in clip.skeleton.joints] == [tuple(channels), tuple(channels[::-1])]
    assert clip.channels.shape == (3, 2 * count)
    assert np.all(clip.channels == 1.5)
    round_trips(clip)


def test_position_only_joints_and_rotations_before_positions():
    rot_first = ["Zrotation", "Xrotation", "Yrotation", "Xposition", "Yposition", "Zposition"]
    leaf = joint("JOINT", "Prop", ["Xposition", "Yposition", "Zposition"])
    mid = joint("JOINT", "Arm", rot_first, leaf)
    text = bvh(joint("ROOT", "Root", ["Xposition", "Yposition", "Zposition"], mid), ["1 2 3 " * 4])
    clip = parse_bvh(text, FILE)
    sk = clip.skeleton
    assert [j.channels for j in sk.joints][1] == tuple(rot_first)
    assert sk.rotation_order[1] == "ZXY"
    assert list(sk.position_columns[1]) == [6, 7, 8]
    assert list(sk.position_columns[2]) == [9, 10, 11]
    round_trips(clip)


def test_zero_frames_and_zero_channels():
    no_rows = parse_bvh(bvh(joint("ROOT", "Hips", ["Zrotation"]), [], frames=0), FILE)
    assert no_rows.n_frames == 0 and no_rows.channels.shape == (0, 1)
    round_trips(no_rows)
    no_channels = parse_bvh(bvh(joint("ROOT", "Prop", []), [], frames=4), FILE)
    assert no_channels.n_frames == 4 and no_channels.channels.shape == (4, 0)
    round_trips(no_channels)


def test_very_long_and_unusual_names():
    names = ["N" * 10_000, "mixamorig:Left Hand.001", "Épaule gauche", "肩", "a{b"]
    inner = ""
    for i, name in reversed(list(enumerate(names[1:], start=1))):
        inner = joint("JOINT", name, ["Xrotation"], inner, offset=f"{i} 0 0")
    clip = parse_bvh(bvh(joint("ROOT", names[0], ["Xrotation"], inner), ["1 2 3 4 5"]), FILE)
    assert clip.skeleton.names == tuple(names)
    round_trips(clip)


def test_many_roots():
    roots = "".join(joint("ROOT", f"Prop{i}", ["Xposition"], offset=f"{i} 0 0") for i in range(200))
    clip = parse_bvh(bvh(roots, [" ".join(["0.5"] * 200)] * 2), FILE)
    assert len(clip.skeleton.roots) == 200 and clip.channels.shape == (2, 200)
    round_trips(clip)


def test_a_deep_chain():
    depth = 2000
    inner = ""
    for i in reversed(range(1, depth)):
        inner = joint("JOINT", f"J{i}", ["Zrotation"], inner, offset="0 1 0")
    clip = parse_bvh(bvh(joint("ROOT", "J0", ["Zrotation"], inner), ["0 " * depth]), FILE)
    assert clip.skeleton.n_joints == depth
    round_trips(clip)


@pytest.mark.parametrize(
    ("label", "frame_time"),
    [
        ("plain", "0.0333333"),
        ("exponent", "4.1666e-2"),
        ("integer", "1"),
        ("long", "0.04170837504"),
    ],
)
def test_frame_time_text_is_kept_verbatim(label: str, frame_time: str):
    clip = parse_bvh(bvh(joint("ROOT", "Hips", ["Xrotation"]), ["1"], ft=frame_time), FILE)
    assert clip.frame_time_text == frame_time and clip.frame_time == float(frame_time)
    assert f"\nFrame Time: {frame_time}\n" in format_bvh(clip)


def test_a_frames_count_that_disagrees_warns_and_the_rows_win():
    clip = parse_bvh(bvh(joint("ROOT", "Hips", ["Xrotation"]), ["1", "2"], frames=7), FILE)
    assert clip.n_frames == 2 and clip.warnings
    assert "\nFrames: 2\n" in format_bvh(clip)


# ----------------------------------------------------------------------------- refusals
GOOD = bvh(joint("ROOT", "Hips", ["Xposition", "Yposition", "Zrotation"]), ["1 2 3", "4 5 6"])
# label: (text, line the error must name)
BAD = {
    "comment_before_hierarchy": ("# exported by X\n" + GOOD, 1),
    "comment_in_hierarchy": (GOOD.replace("OFFSET", "// hips\nOFFSET"), 4),
    "seven_channels": (GOOD.replace("CHANNELS 3 Xposition", "CHANNELS 7 Xposition"), 5),
    "negative_channel_count": (GOOD.replace("CHANNELS 3", "CHANNELS -3"), 5),
    "count_mismatch": (GOOD.replace("CHANNELS 3", "CHANNELS 2"), 5),
    "unknown_channel": (GOOD.replace("Zrotation", "Zrot"), 5),
    "channel_twice": (GOOD.replace("Yposition", "Xposition"), 5),
    "offset_two_numbers": (GOOD.replace("OFFSET 1 2 3", "OFFSET 1 2"), 4),
    "offset_not_a_number": (GOOD.replace("OFFSET 1 2 3", "OFFSET 1 2 x"), 4),
    "offset_nan": (GOOD.replace("OFFSET 1 2 3", "OFFSET 1 2 nan"), 4),
    "missing_close_brace": (GOOD.replace("}\nMOTION", "MOTION"), 6),
    "extra_close_brace": (GOOD.replace("}\nMOTION", "}\n}\nMOTION"), 7),
    "duplicate_joint": (GOOD.replace("}\nMOTION", "JOINT Hips\n{\nOFFSET 0 0 0\n}\n}\nMOTION"), 6),
    "no_motion": (GOOD.split("MOTION")[0], 7),
    "no_frames_line": (GOOD.replace("Frames: 2\n", ""), 9),  # the first row is not "Frames:"
    "frames_negative": (GOOD.replace("Frames: 2", "Frames: -2"), 8),
    "frames_not_integer": (GOOD.replace("Frames: 2", "Frames: 2.5"), 8),
    "frame_time_zero": (GOOD.replace("Frame Time: 0.04", "Frame Time: 0"), 9),
    "frame_time_negative": (GOOD.replace("Frame Time: 0.04", "Frame Time: -0.04"), 9),
    "frame_time_comma": (GOOD.replace("Frame Time: 0.04", "Frame Time: 0,04"), 9),
    "frame_time_missing": (GOOD.replace("Frame Time: 0.04", "Frame Time:"), 9),
    "short_row": (GOOD.replace("4 5 6", "4 5"), 11),
    "long_row": (GOOD.replace("4 5 6", "4 5 6 7"), 11),
    "nan_value": (GOOD.replace("4 5 6", "4 nan 6"), 11),
    "inf_value": (GOOD.replace("4 5 6", "4 inf 6"), 11),
    "overflow_value": (GOOD.replace("4 5 6", "4 1e999 6"), 11),
    "msvc_nan": (GOOD.replace("4 5 6", "4 -1.#IND 6"), 11),
    "decimal_comma": (GOOD.replace("4 5 6", "4 5,5 6"), 11),
    "unicode_minus": (GOOD.replace("4 5 6", "4 \u22125 6"), 11),
    "ctrl_z_at_end": (GOOD + "\x1a", 12),
    "nul_byte": (GOOD.replace("4 5 6", "4 5\x006"), 11),
    "empty": ("", 1),
    "blank": ("\n \n\t\n", 1),
    "only_hierarchy_word": ("HIERARCHY\n", 2),
}


@pytest.mark.parametrize("label", sorted(BAD))
def test_invalid_files_are_refused_with_file_and_line(label: str):
    text, line = BAD[label]
    with pytest.raises(BVHError) as info:
        parse_bvh(text, FILE)
    err = info.value
    assert err.path == FILE and err.line == line, (label, str(err))
    assert str(err).startswith(f"{FILE}: line {line}: "), str(err)


@pytest.mark.parametrize("path", sorted(TEST_DATA.glob("bad_*.bvh")), ids=lambda p: p.name)
def test_malformed_files_on_disk_name_file_and_line(path: Path):
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    assert info.value.path == str(path) and info.value.line is not None
    assert str(info.value).startswith(f"{path}: line {info.value.line}: ")


def test_unreadable_paths_are_refused_naming_the_file(tmp_path: Path):
    for target in (tmp_path, tmp_path / "missing.bvh"):
        with pytest.raises(BVHError) as info:
            read_bvh(target)
        assert str(info.value).startswith(f"{target}: cannot read")


def test_every_truncation_of_a_real_file_reads_or_is_refused_with_a_line():
    raw = (shared_bvh_files()[0].parent / "pybvh_test2_yxz_crlf.bvh").read_text()
    cut_points = np.linspace(0, len(raw), 97).astype(int)
    for cut in cut_points:
        try:
            clip = parse_bvh(raw[:cut], FILE)
        except BVHError as exc:
            assert exc.line is not None and str(exc).startswith(f"{FILE}: line "), str(exc)
        else:
            round_trips(clip)


# ----------------------------------------------------------------------------- edited clips
@pytest.mark.parametrize("decimals", [0, 1, 4])
def test_an_edit_is_not_rounded_away_by_a_coarse_source_precision(decimals: int):
    # Real files print few decimals (pfnn_hierarchy_meters_crlf.bvh: one decimal, in metres):
    # an edited value must still be written closely enough to keep the edit (here 1e-6).
    values = " ".join(f"{v:.{decimals}f}" for v in (1, 2, 3, 10, 20))
    text = bvh(joint("ROOT", "Hips", ["Xposition", "Yposition", "Zposition", "Zrotation",
                                      "Xrotation"]), [values, values])  # fmt: skip
    clip = parse_bvh(text, FILE)
    assert clip.decimals == decimals
    edited = clip.channels.copy()
    edited[1] += [0.0312345, -0.0049, 0.0, 12.3456789, 0.0]
    written = parse_bvh(format_bvh(clip.with_channels(edited)), FILE)
    assert np.abs(written.channels - edited).max() <= 1e-6
    # The frame the edit left alone is still printed exactly as the source printed it.
    assert format_bvh(clip.with_channels(edited)).splitlines()[-2] == values
