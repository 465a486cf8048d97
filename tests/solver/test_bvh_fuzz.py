"""Fuzzing the reader: mutated real files and random text give a valid Clip or a BVHError, only."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from solver.clip import Clip
from solver.errors import BVHError
from solver.files.bvh import format_bvh, parse_bvh, read_bvh
from tests.conftest import SHARED_BVH, TEST_DATA

# Small real files (fast to parse many times) plus the hand-written quirky one.
SEEDS = [
    (SHARED_BVH / name).read_bytes()
    for name in (
        "simple_2joints.bvh",
        "frame_time_23976fps_2joints.bvh",
        "sinusoidal_4joints_60fps.bvh",
        "pfnn_hierarchy_meters_crlf.bvh",
        "geno_lafan1_resolved_bind_fingers.bvh",
    )
] + [(TEST_DATA / name).read_bytes() for name in ("quirks.bvh", "two_roots.bvh")]

TOKENS = [
    "HIERARCHY", "ROOT", "JOINT", "End", "Site", "End Site", "OFFSET", "CHANNELS", "{", "}",
    "MOTION", "Frames:", "Frame Time:", "Xposition", "Yrotation", "Zrotation", "0", "1", "3",
    "6", "-1", "0.5", ".5", "1e-3", "nan", "inf", "Hips", "Hips", "a b", "é", "\x00",
]  # fmt: skip
SEPARATORS = [" ", "\t", "\n", "\r\n", "\r", ""]


def check(data: bytes, tmp_dir) -> None:
    """The property: read_bvh returns a consistent Clip or raises BVHError, nothing else."""
    path = tmp_dir / "fuzz.bvh"
    path.write_bytes(data)
    try:
        clip = read_bvh(path)
    except BVHError as e:
        assert e.path == str(path)
        assert e.line is None or 1 <= e.line <= data.count(b"\n") + data.count(b"\r") + 1
        return
    assert isinstance(clip, Clip)
    assert clip.channels.shape[1] == clip.skeleton.n_channels
    assert np.isfinite(clip.channels).all() and clip.frame_time > 0
    again = parse_bvh(format_bvh(clip))
    assert np.array_equal(again.channels, clip.channels)
    assert again.skeleton.names == clip.skeleton.names


@st.composite
def mutated(draw) -> bytes:
    data = bytearray(draw(st.sampled_from(SEEDS)))
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["truncate", "flip", "delete_line", "duplicate_line"]))
        if kind == "truncate":
            del data[draw(st.integers(0, len(data))) :]
        elif kind == "flip" and data:
            i = draw(st.integers(0, len(data) - 1))
            data[i] = draw(st.integers(0, 255))
        elif kind in ("delete_line", "duplicate_line"):
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            if kind == "delete_line":
                del lines[i]
            else:
                lines.insert(i, lines[i])
            data = bytearray(b"\n".join(lines))
    return bytes(data)


token_text = st.lists(
    st.tuples(st.sampled_from(TOKENS), st.sampled_from(SEPARATORS)), max_size=80
).map(lambda pairs: "".join(t + s for t, s in pairs).encode("utf-8"))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=mutated())
def test_mutated_real_files(data: bytes, fuzz_dir):
    check(data, fuzz_dir)


@settings(max_examples=200, deadline=None)
@given(data=token_text)
def test_random_bvh_like_text(data: bytes, fuzz_dir):
    check(data, fuzz_dir)


@settings(max_examples=100, deadline=None)
@given(data=st.binary(max_size=2000) | st.text(max_size=500).map(str.encode))
def test_random_bytes(data: bytes, fuzz_dir):
    check(data, fuzz_dir)


def test_a_header_only_prefix_of_a_real_file_is_valid():
    # Cutting a file right after its header leaves a valid zero-frame clip, with a warning.
    text = (SHARED_BVH / "simple_2joints.bvh").read_text()
    cut = text[: text.index("Frame Time: 0.033333333") + len("Frame Time: 0.033333333")]
    clip = parse_bvh(cut)
    assert clip.n_frames == 0 and clip.warnings == ("Frames: says 2 but 0 rows were read",)
