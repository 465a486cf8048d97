"""BVH writer: every file round-trips to identical skeletons and identical floats."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.clip import Clip
from solver.files.bvh import format_bvh, parse_bvh, read_bvh, write_bvh
from solver.skeleton import CHANNEL_NAMES, Joint, Skeleton
from tests.conftest import SHARED_BVH, TEST_DATA, shared_bvh_files
from tests.solver.clip_asserts import assert_same_clip

VALID_TEST_DATA = sorted(p for p in TEST_DATA.glob("*.bvh") if not p.name.startswith("bad_"))
ALL = shared_bvh_files() + VALID_TEST_DATA


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_round_trip_is_exact_and_idempotent(path: Path):
    clip = read_bvh(path)
    text = format_bvh(clip)
    again = parse_bvh(text)
    assert_same_clip(clip, again)
    assert again.decimals == clip.decimals
    assert again.warnings == ()  # the frame count written is the rows written
    assert format_bvh(again) == text


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.name)
def test_values_are_printed_at_the_source_precision(path: Path):
    clip = read_bvh(path)
    rows = format_bvh(clip).split("Frame Time: ", 1)[1].split("\n")[1:-1]
    assert len(rows) == clip.n_frames
    if clip.decimals is None or not rows:
        return
    tokens = " ".join(rows).split()
    assert len(tokens) == clip.channels.size
    after_dot = {len(t.partition(".")[2]) for t in tokens}
    assert after_dot == {clip.decimals}


def test_write_bvh_to_disk_and_read_back(tmp_path):
    clip = read_bvh(TEST_DATA / "quirks.bvh")
    out = tmp_path / "out.bvh"
    write_bvh(clip, out)
    data = out.read_bytes()
    assert b"\r" not in data and data.endswith(b"\n")
    assert_same_clip(clip, read_bvh(out))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bvh"]  # no temporary left


def test_output_is_canonical():
    text = format_bvh(read_bvh(TEST_DATA / "quirks.bvh"))
    assert "\r" not in text
    assert re.findall(r"^\t*End Site$", text, flags=re.MULTILINE) == [
        "\t\t\t\tEnd Site",
        "\t\tEnd Site",
    ]
    assert "Frame Time: 0.0417083750417\n" in text
    assert "JOINT Bip01 L UpperArm\n\t{" in text
    for line in text.split("MOTION")[0].splitlines():
        assert line == line.rstrip() and not line.startswith(" ")


def test_frame_time_text_kept_verbatim():
    assert "\nFrame Time: .0083333\n" in format_bvh(read_bvh(SHARED_BVH / "cmu_01_01_jump.bvh"))
    assert "\nFrame Time: 1E-2\n" in format_bvh(read_bvh(TEST_DATA / "exponent_values.bvh"))


def test_changed_frame_time_is_written_not_the_stale_text():
    clip = dataclasses.replace(read_bvh(TEST_DATA / "chain3.bvh"), frame_time=0.01)
    assert parse_bvh(format_bvh(clip)).frame_time == 0.01


def test_edited_rows_keep_the_edit_and_untouched_rows_print_as_the_source():
    clip = read_bvh(TEST_DATA / "chain3.bvh")  # 2 decimals
    channels = clip.channels.copy()
    channels[0] += 1.0 / 3.0  # edit the first frame only
    text = format_bvh(clip.with_channels(channels))
    back = parse_bvh(text)
    # A coarse source must not round the edit away: edited rows keep at least 6 decimals.
    np.testing.assert_allclose(back.channels[0], channels[0], rtol=0, atol=1e-6)
    assert np.array_equal(back.channels[1:], clip.channels[1:])
    source_rows = format_bvh(clip).splitlines()[-(clip.n_frames - 1) :]
    assert text.splitlines()[-(clip.n_frames - 1) :] == source_rows


def test_shortest_repr_when_precision_unknown():
    clip = read_bvh(TEST_DATA / "exponent_values.bvh")
    edited = clip.with_channels(clip.channels + np.pi)
    assert np.array_equal(parse_bvh(format_bvh(edited)).channels, clip.channels + np.pi)


def test_non_finite_values_are_not_written():
    clip = read_bvh(TEST_DATA / "chain3.bvh")
    bad = clip.channels.copy()
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match="frame 1, column 4"):
        format_bvh(clip.with_channels(bad))


def test_joints_out_of_depth_first_order_keep_their_columns():
    # Joint 2 hangs from root 0 but is listed after root 1: the file must follow depth-first order.
    sk = Skeleton(
        [
            Joint("A", -1, (0, 0, 0), ("Xposition",)),
            Joint("B", -1, (1, 0, 0), ("Yposition",)),
            Joint("C", 0, (0, 1, 0), ("Zrotation",), ((0, 1, 0),)),
        ]
    )
    clip = Clip(sk, np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]), 0.1)
    back = parse_bvh(format_bvh(clip))
    assert back.skeleton.names == ("A", "C", "B")
    for name in "ABC":
        assert np.array_equal(
            back.channels[:, list(back.skeleton.columns(back.skeleton.index(name)))],
            clip.channels[:, list(sk.columns(sk.index(name)))],
        )


def test_offsets_read_back_as_the_same_floats():
    sk = Skeleton(
        [Joint("A", -1, (0.1 + 0.2, 1e-9, -123456.789e3), ()), Joint("B", 0, (1 / 3, 0, 0))]
    )
    clip = Clip(sk, np.zeros((1, 0)), 1 / 30)
    text = format_bvh(clip)
    offsets = re.findall(r"OFFSET (.*)", text)
    assert offsets[0] == "0.30000000000000004 0.000000001 -123456789"  # positional, shortest
    assert np.array_equal(parse_bvh(text).skeleton.offsets, sk.offsets)


def test_failed_write_leaves_the_existing_file_untouched(tmp_path):
    out = tmp_path / "out.bvh"
    out.write_text("keep me")
    clip = read_bvh(TEST_DATA / "chain3.bvh")
    bad = clip.channels.copy()
    bad[0, 0] = np.inf
    with pytest.raises(ValueError):
        write_bvh(clip.with_channels(bad), out)
    assert out.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bvh"]


_names = (
    st.text(alphabet=st.sampled_from(list("abcXYZ09_:.- é")), min_size=1, max_size=12)
    .map(str.strip)
    .filter(bool)
)
# Any double the reader accepts (docs/limits.md: every BVH number within ±1e9).
_floats = st.floats(-1e9, 1e9, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def random_clips(draw) -> tuple[Clip, int | None]:
    """A random skeleton (several roots allowed) and values printed with random precision."""
    n = draw(st.integers(1, 6))
    names = draw(st.lists(_names, min_size=n, max_size=n, unique=True))
    joints = []
    for i, name in enumerate(names):
        parent = draw(st.integers(-1, i - 1)) if i else -1
        channels = tuple(draw(st.permutations(list(CHANNEL_NAMES)))[: draw(st.integers(0, 6))])
        offset = tuple(draw(_floats) for _ in range(3))
        sites = tuple(
            tuple(draw(_floats) for _ in range(3)) for _ in range(draw(st.integers(0, 2)))
        )
        joints.append(Joint(name, parent, offset, channels, sites))
    sk = Skeleton(joints)
    frames = draw(st.integers(0, 4))
    decimals = draw(st.none() | st.integers(0, 9))
    values = np.array([draw(st.floats(-1e6, 1e6)) for _ in range(frames * sk.n_channels)]).reshape(
        frames, sk.n_channels
    )
    if decimals is not None:  # as if read from a file printed with that precision
        values = np.array([[float(f"{v:.{decimals}f}") for v in row] for row in values])
        values = values.reshape(frames, sk.n_channels)
    frame_time = draw(st.floats(1e-4, 1.0))
    return Clip(sk, values, frame_time, decimals=decimals), decimals


@settings(max_examples=150, deadline=None)
@given(case=random_clips())
def test_random_clips_round_trip_exactly(case):
    clip, _ = case
    text = format_bvh(clip)
    back = parse_bvh(text)
    assert_same_clip_except_text(clip, back)
    # Once read from a file, writing is idempotent (the first write may change the precision of
    # an in-memory clip with no recorded precision; its values are exact either way).
    text2 = format_bvh(back)
    assert format_bvh(parse_bvh(text2)) == text2
    if clip.decimals is not None and clip.n_frames and clip.skeleton.n_channels:
        assert text2 == text


def assert_same_clip_except_text(a: Clip, b: Clip) -> None:
    """`b` equals `a` joint by joint, compared by name: the file lists joints depth-first, which
    an in-memory skeleton need not. `a` came from memory (no frame time text)."""
    sa, sb = a.skeleton, b.skeleton
    assert sorted(sa.names) == sorted(sb.names)
    for name in sa.names:
        ja, jb = sa.joints[sa.index(name)], sb.joints[sb.index(name)]
        parent_a = sa.names[ja.parent] if ja.parent >= 0 else None
        parent_b = sb.names[jb.parent] if jb.parent >= 0 else None
        assert (ja.name, parent_a, ja.channels, ja.end_sites) == (
            jb.name,
            parent_b,
            jb.channels,
            jb.end_sites,
        )
        assert np.array_equal(ja.offset, jb.offset)
        cols_a = list(sa.columns(sa.index(name)))
        cols_b = list(sb.columns(sb.index(name)))
        assert np.array_equal(a.channels[:, cols_a], b.channels[:, cols_b])
    assert a.n_frames == b.n_frames
    assert a.frame_time == b.frame_time
