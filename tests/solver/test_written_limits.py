"""What DefMove writes, DefMove reads: a clip within every limit of the reader is written in a
form the reader accepts (rows, hierarchy, file size), at the limits (docs/limits.md, "What is
written is read").

The writer keeps the source's decimals; the reader takes a value of hundreds of decimals in a
row of a few channels, and the source's precision applies to every value: such a row was
written up to six times longer than the row limit and refused by our own reader."""

from __future__ import annotations

import numpy as np
import pytest

from solver import limits
from solver.cli.pipeline import check_readable_values
from solver.clip import Clip
from solver.errors import BVHError, NonFiniteOutputError
from solver.files import bvh_writer
from solver.files.bvh import format_bvh, parse_bvh
from solver.skeleton import Joint, Skeleton

SIX = "Xposition Yposition Zposition Zrotation Xrotation Yrotation"


def _head(name: str = "a", offset: str = "0 0 0") -> str:
    return (
        f"HIERARCHY\nROOT {name} {{\nOFFSET {offset}\nCHANNELS 6 {SIX}\n"
        "End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n"
    )


HEAD = _head()


def _round_trip(text: str) -> tuple[Clip, Clip, str]:
    clip = parse_bvh(text, "source.bvh")
    written = format_bvh(clip)
    again = parse_bvh(written, "written.bvh")
    assert np.array_equal(again.channels, clip.channels)
    assert again.skeleton.names == clip.skeleton.names
    assert [j.offset for j in again.skeleton.joints] == [j.offset for j in clip.skeleton.joints]
    return clip, again, written


def test_a_value_as_long_as_the_row_limit_allows_is_written_readably():
    row_limit = limits.MAX_ROW_BYTES_PER_VALUE * 6 + limits.ROW_SLACK_BYTES
    long = "0." + "1" * (row_limit - 2 - 5 * 12)  # the rest of the row: 5 values of 11 + spaces
    row = " ".join(["-1000000000"] * 5 + [long])
    assert len(row) == row_limit
    clip, _, written = _round_trip(HEAD + row + "\n" + row + "\n")
    assert clip.decimals == len(long) - 2  # thousands of decimals
    rows = written.split("Frame Time: 0.01\n")[1].splitlines()
    assert max(map(len, rows)) <= 6 * (limits.MAX_WRITTEN_VALUE_CHARS + 1)


@pytest.mark.parametrize("decimals", [6, bvh_writer.MAX_FIXED_DECIMALS])
def test_values_at_the_range_limit_with_the_most_fixed_decimals_fit(decimals):
    value = "-1000000000." + "0" * decimals
    row = " ".join([value] * 6)
    clip, again, written = _round_trip(HEAD + row + "\n" + row + "\n")
    assert clip.decimals == decimals == again.decimals  # printed as the source printed it
    assert f"\n{row}\n" in written
    assert len(value) <= limits.MAX_WRITTEN_VALUE_CHARS


def test_more_decimals_than_the_fixed_form_takes_are_written_exactly_and_shorter():
    row = " ".join(["0.1234567890123456789"] * 6)
    clip, again, written = _round_trip(HEAD + row + "\n" + row + "\n")
    assert clip.decimals == 19 and again.decimals is not None
    assert "\n" + " ".join(["0.12345678901234568"] * 6) + "\n" in written


def test_the_largest_clip_the_reader_takes_is_written_within_the_file_limit():
    # Every value written takes at most MAX_WRITTEN_VALUE_CHARS and one separator; a row of no
    # channels is one newline; the header lines are bounded by the reader's own limits.
    rows = max(
        limits.MAX_VALUES * (limits.MAX_WRITTEN_VALUE_CHARS + 1),
        limits.MAX_FRAMES,
    )
    header = len("MOTION\nFrames: \nFrame Time: \n") + 7 + limits.MAX_NUMBER_CHARS
    assert rows + limits.MAX_HIERARCHY_BYTES + header <= limits.MAX_BVH_BYTES
    assert limits.MAX_WRITTEN_VALUE_CHARS + 1 <= limits.MAX_ROW_BYTES_PER_VALUE
    for x in (-1e9, -123456789.12345679, -2.2250738585072014e-308, -1.2345678901234567e-100):
        assert len(repr(x)) <= limits.MAX_WRITTEN_VALUE_CHARS
    assert len(f"{-1e9:.{bvh_writer.MAX_FIXED_DECIMALS}f}") <= limits.MAX_WRITTEN_VALUE_CHARS


def test_tiny_offsets_are_written_short_real_ones_as_before():
    text = _head(offset="1e-300 -5e-324 0.0000000000000000635784429")
    _, _, written = _round_trip(text + "0 0 0 0 0 0\n0 0 0 0 0 0\n")
    assert "OFFSET 1e-300 -5e-324 0.0000000000000000635784429\n" in written


@pytest.mark.parametrize("name", ["a{", "{", "a {", "x}y{"])
def test_a_name_ending_with_a_brace_reads_back(name):
    clip, again, _ = _round_trip(_head(name) + "0 0 0 0 0 0\n0 0 0 0 0 0\n")
    assert clip.skeleton.names == (name,) == again.skeleton.names


# ----------------------------------------------------------------------------- hierarchy
def _worst_joint_and_site_bytes() -> int:
    """The most bytes the writer spends on one joint and one End Site besides the name: deeper
    than the indentation stops, six channels, every OFFSET number at the positional limit."""
    x = -float("0." + "0" * 14 + "9" * 15)
    assert len(np.format_float_positional(x, unique=True, trim="-")) == 32
    n = 40
    joints = [
        Joint(f"j{i}", i - 1, (x, x, x), tuple(SIX.split()), ((x, x, x),) if i == n - 1 else ())
        for i in range(n)
    ]
    size = bvh_writer.hierarchy_bytes(Skeleton(joints))
    return (size - sum(len(j.name) for j in joints)) // (n - 1) + 1


def test_a_hierarchy_below_the_check_is_written_within_the_limit():
    worst = _worst_joint_and_site_bytes()
    assert worst <= 600  # as limits.WRITTEN_HIERARCHY_CHECK_BYTES says
    # Names read as latin-1 may double in UTF-8; everything else is the writer's own.
    most = 2 * limits.WRITTEN_HIERARCHY_CHECK_BYTES + worst * max(
        limits.MAX_JOINTS, limits.MAX_END_SITES
    )
    assert most <= limits.MAX_HIERARCHY_BYTES


def _wide(names: list[bytes]) -> bytes:
    lines = [b"HIERARCHY", b"ROOT " + names[0], b"{", b"CHANNELS 1 Xrotation"]
    for name in names[1:]:
        lines += [b"JOINT " + name, b"{", b"}"]
    lines += [b"}", b"MOTION", b"Frames: 1", b"Frame Time: 0.01", b"0", b""]
    return b"\n".join(lines)


def test_a_hierarchy_whose_written_form_is_over_the_limit_is_refused_when_read(tmp_path):
    from solver.files.bvh import read_bvh

    # 9,000 joints with latin-1 names of 1,000 bytes: 9.1 MB read, 18 MB in UTF-8 and more
    # with the OFFSET and CHANNELS lines the writer adds.
    names = [b"\xe9" * 1000 + b"%d" % i for i in range(9000)]
    path = tmp_path / "wide.bvh"
    path.write_bytes(_wide(names))
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    message = str(info.value)
    assert message.startswith(f"{path}: line 2: the hierarchy as DefMove writes it")
    assert "16,777,216 bytes (16 MiB)" in message


def test_a_large_hierarchy_whose_written_form_fits_is_read_written_and_read_again(tmp_path):
    names = [b"n" * 900 + b"%d" % i for i in range(9000)]  # ASCII: written as long as read
    clip = parse_bvh(_wide(names).decode("ascii"), "wide.bvh")
    again = parse_bvh(format_bvh(clip), "again.bvh")
    assert again.skeleton.names == clip.skeleton.names


# ----------------------------------------------------------------------------- edited values
def _clip(value: float) -> Clip:
    sk = Skeleton([Joint("hips", -1, (0.0, 0.0, 0.0), tuple(SIX.split()), ())])
    ch = np.zeros((3, 6))
    ch[2, 1] = value
    return Clip(sk, ch, 0.01)


def test_an_edited_value_beyond_the_reader_range_is_refused_not_written():
    check_readable_values(_clip(1e9))
    with pytest.raises(NonFiniteOutputError) as info:
        check_readable_values(_clip(-2.5e9), "clip.bvh", "set.json")
    message = str(info.value)
    assert message.startswith("clip.bvh: frame 2: the solve with set.json gives hips.Yposition")
    assert "-2.5e+09" in message and "±1e+09" in message
    with pytest.raises(ValueError, match="out of range"):
        format_bvh(_clip(2e9))
