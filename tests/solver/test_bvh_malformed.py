"""Malformed BVH: each case raises a BVHError naming the file, the 1-based line and the fault."""

from __future__ import annotations

import pytest

from solver.errors import BVHError, InputError
from solver.files.bvh import parse_bvh, read_bvh
from tests.conftest import SHARED_BVH, TEST_DATA

# Line numbers on the right are the ones the cases below refer to.
BASE_LINES = [
    "HIERARCHY",  # 1
    "ROOT Hips",  # 2
    "{",  # 3
    "\tOFFSET 0 0 0",  # 4
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",  # 5
    "\tJOINT Spine",  # 6
    "\t{",  # 7
    "\t\tOFFSET 0 10 0",  # 8
    "\t\tCHANNELS 3 Zrotation Xrotation Yrotation",  # 9
    "\t\tEnd Site",  # 10
    "\t\t{",  # 11
    "\t\t\tOFFSET 0 5 0",  # 12
    "\t\t}",  # 13
    "\t}",  # 14
    "}",  # 15
    "MOTION",  # 16
    "Frames: 2",  # 17
    "Frame Time: 0.0333333",  # 18
    "0 90 0 0 0 0 1 2 3",  # 19
    "1 91 1 5 5 5 2 3 4",  # 20
]


def _text(edits: dict[int, str | None] | None = None, insert: dict[int, str] | None = None) -> str:
    """BASE with 1-based lines replaced (None deletes) and lines inserted before a line number."""
    out = []
    for n, line in enumerate(BASE_LINES, start=1):
        if insert and n in insert:
            out.append(insert[n])
        if edits and n in edits:
            if edits[n] is not None:
                out.append(edits[n])
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def test_base_text_is_valid():
    clip = parse_bvh(_text())
    assert clip.n_frames == 2 and clip.skeleton.names == ("Hips", "Spine")


# (case id, line number, what that line becomes, words the message must contain): one line of
# BASE_LINES made faulty, and the error names that very line.
FAULTY_LINE = [
    ("short row", 20, "1 91 1 5 5 5 2 3", "short motion row: 8 values, expected 9"),
    ("long row", 19, "0 90 0 0 0 0 1 2 3 4", "long motion row: 10 values"),
    ("non-numeric", 20, "1 91 1 5 abc 5 2 3 4", "non-numeric motion value 'abc'"),
    ("malformed number", 20, "1 91 1 5 1.2.3 5 2 3 4", "non-numeric motion value"),
    ("lone sign", 19, "0 90 0 - 0 0 1 2 3", "non-numeric motion value '-'"),
    ("comma decimal", 19, "0 90,5 0 0 0 0 1 2 3", "non-numeric motion value '90,5'"),
    (
        "unknown channel",
        9,
        "\t\tCHANNELS 3 Zrotation Xrotation Qrotation",
        "unknown channel 'Qrotation'",
    ),
    (
        "channel count",
        9,
        "\t\tCHANNELS 4 Zrotation Xrotation Yrotation",
        "CHANNELS says 4 but lists 3",
    ),
    ("channel twice", 9, "\t\tCHANNELS 3 Zrotation Xrotation Zrotation", "twice"),
    ("channel count not a number", 9, "\t\tCHANNELS x Zrotation", "needs a count"),
    ("negative frames", 17, "Frames: -2", "negative frame count -2"),
    ("fractional frames", 17, "Frames: 2.5", "whole number"),
    ("zero frame time", 18, "Frame Time: 0", "frame time must be positive"),
    ("negative frame time", 18, "Frame Time: -0.03", "frame time must be positive"),
    ("frame time text", 18, "Frame Time: fast", "needs a number"),
    ("duplicate names", 6, "\tJOINT Hips", "duplicate joint name 'Hips'"),
    ("nan", 20, "1 91 nan 5 5 5 2 3 4", "non-finite motion value 'nan'"),
    ("inf", 19, "0 90 0 0 -inf 0 1 2 3", "non-finite motion value '-inf'"),
    ("overflow", 20, "1 91 1 5 5 5 2 3 1e999", "out of range"),
    ("offset nan", 8, "\t\tOFFSET 0 nan 0", "not a number: 'nan'"),
    ("offset short", 8, "\t\tOFFSET 0 10", "OFFSET needs 3 numbers, found 2"),
    ("offset overflow", 12, "\t\t\tOFFSET 0 1e400 0", "out of range"),
    ("joint outside root", 2, "JOINT Hips", "expected 'ROOT'"),
    ("root without name", 2, "ROOT", "ROOT without a name"),
    ("root inside joint", 6, "\tROOT Spine", "ROOT inside joint 'Hips'"),
    ("junk keyword", 8, "\t\tOFSET 0 10 0", "unexpected 'OFSET'"),
    ("end without site", 10, "\t\tEnd Sight", "expected 'End Site'"),
    ("nul byte", 4, "\tOFFSET 0 0\x00 0", "binary data"),
]
# (case id, text, expected line, words the message must contain): lines deleted or inserted,
# and whole texts.
OTHER_FAULTS = [
    ("no hierarchy", _text({1: None}), 1, "expected 'HIERARCHY'"),
    ("no motion", "\n".join(BASE_LINES[:15]) + "\n", 16, "no MOTION section"),
    ("unclosed brace", _text({14: None}), 15, "unbalanced braces"),
    ("extra brace", _text(insert={16: "}"}), 16, "unbalanced braces"),
    ("missing frame time", _text({18: None}), 18, "missing 'Frame Time:'"),
    ("missing frames", _text({17: None}), 18, "missing 'Frames:'"),
    ("frame time only", "\n".join(BASE_LINES[:16]) + "\nFrames: 0\n", 17, "'Frame Time:'"),
    ("end site channels", _text(insert={12: "\t\t\tCHANNELS 0"}), 12, "in an End Site"),
    ("end site no offset", _text({12: None}), 10, "End Site without OFFSET"),
    ("no brace after joint", _text({7: None}), 7, "expected '{' after JOINT Spine"),
    ("second offset", _text(insert={9: "\t\tOFFSET 1 1 1"}), 9, "second OFFSET"),
    ("empty text", "", 1, "empty file"),
    ("blank text", "  \n\t\n\r\n", 1, "empty file"),
    ("hierarchy only", "HIERARCHY\n", 2, "no ROOT"),
]
CASES = [
    *((case, _text({n: line}), n, words) for case, n, line, words in FAULTY_LINE),
    *OTHER_FAULTS,
]


@pytest.mark.parametrize(
    ("text", "line", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_malformed_text_is_refused_with_file_line_and_reason(text: str, line: int, words: str):
    with pytest.raises(BVHError) as e:
        parse_bvh(text, "clip.bvh")
    err = e.value
    assert isinstance(err, InputError)
    assert err.path == "clip.bvh" and err.line == line
    assert words in err.message
    assert str(err).startswith(f"clip.bvh: line {line}: ")


@pytest.mark.parametrize(
    ("text", "line", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_line_numbers_hold_with_crlf(text: str, line: int, words: str):
    with pytest.raises(BVHError) as e:
        parse_bvh(text.replace("\n", "\r\n"), "clip.bvh")
    assert e.value.line == line and words in e.value.message


FILES = [
    ("bad_empty.bvh", 1, "empty file"),
    ("bad_no_hierarchy.bvh", 1, "expected 'HIERARCHY'"),
    ("bad_no_motion.bvh", 7, "no MOTION section"),
    ("bad_short_row.bvh", 11, "short motion row"),
    ("bad_non_numeric.bvh", 12, "non-numeric motion value 'x2'"),
    ("bad_unbalanced_braces.bvh", 11, "unbalanced braces"),
    ("bad_unknown_channel.bvh", 5, "unknown channel 'Wrotation'"),
    ("bad_negative_frames.bvh", 8, "negative frame count"),
    ("bad_binary.bvh", 3, "binary data"),
]


@pytest.mark.parametrize(("name", "line", "words"), FILES, ids=[f[0] for f in FILES])
def test_malformed_files_in_test_data(name: str, line: int, words: str):
    path = TEST_DATA / name
    with pytest.raises(BVHError) as e:
        read_bvh(path)
    assert e.value.path == str(path) and e.value.line == line
    assert words in e.value.message
    assert str(path) in str(e.value)


def test_garbage_without_nul_bytes():
    garbage = bytes(range(128, 256)) * 4
    with pytest.raises(BVHError, match="expected 'HIERARCHY'"):
        parse_bvh(garbage.decode("latin-1"), "g.bvh")


def test_bad_row_deep_in_a_real_file_names_that_row():
    src = SHARED_BVH / "cmu_jumping_jacks_30fps.bvh"
    lines = src.read_text().split("\n")
    header = next(i for i, s in enumerate(lines) if s.startswith("Frame Time")) + 1
    row = 100  # 0-based motion row
    values = lines[header + row].split()
    values[7] = "7.5x"
    lines[header + row] = " ".join(values)
    with pytest.raises(BVHError) as e:
        parse_bvh("\n".join(lines), str(src))
    assert e.value.line == header + row + 1
    assert "'7.5x'" in e.value.message
    values.pop()  # now a short row on the same line
    values[7] = "7.5"
    lines[header + row] = " ".join(values)
    with pytest.raises(BVHError) as e:
        parse_bvh("\n".join(lines), str(src))
    assert e.value.line == header + row + 1 and "short motion row" in e.value.message
