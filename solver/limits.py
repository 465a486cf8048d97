"""The largest input DefMove accepts: one place for every limit (documented in docs/limits.md).

Each limit sits far above every real clip and constraint set (the largest shared clip has 75
joints, 2,752 frames and 2.4 MB; a 100,000-frame capture and a 500-joint rig pass) and far below
what would exhaust the memory or the time of a 2-core, 24 GiB machine. Input beyond a limit is
refused before the work it would cost is done, with the usual message: the file, the line or JSON
path, what is wrong and the limit (exit status 2, nothing written).
"""

from __future__ import annotations

# ----------------------------------------------------------------------------- BVH files
MAX_BVH_BYTES = 1280 * 1024 * 1024
"""A BVH file's size in bytes (1.25 GiB): what the writer may write of the largest clip the
reader accepts (MAX_VALUES values of MAX_WRITTEN_VALUE_CHARS and a separator each, the
hierarchy, the header), so that every file DefMove writes is one it reads; 16 times the text of
a 100,000-frame CMU capture."""

MAX_HIERARCHY_BYTES = 16 * 1024 * 1024
"""The text before the MOTION line (16 MiB: a 10,000-joint hierarchy is about 2 MB)."""

MAX_JOINTS = 10_000
"""ROOT and JOINT entries of one file."""

MAX_END_SITES = 10_000
"""End Site blocks of one file."""

MAX_DEPTH = 10_000
"""Joints nested in one another (a root alone has depth 1; real rigs stay under 30): as many
as the joints, so any chain the joint limit allows is read (the explicit-stack parser and
writer have no recursion to exhaust)."""

MAX_CHANNELS_PER_JOINT = 6
"""Channels of one joint: each of X/Y/Z position and rotation at most once."""

MAX_NAME_CHARS = 10_000
"""Characters of a joint name, in a BVH file and in a constraint set."""

MAX_FRAMES = 2_000_000
"""Frames of one clip (4.6 hours at 120 fps), from the rows or from a `Frames:` line."""

MAX_VALUES = 50_000_000
"""Frames × channels of one clip (the channel array: 400 MB of float64)."""

MAX_JOINT_FRAMES = 20_000_000
"""Frames × joints of one clip (the posed skeleton the solver and the report compute)."""

MAX_ABS_BVH_NUMBER = 1e9
"""|x| of every OFFSET, End Site and motion value (a kilometre in millimetres, 2.8 million
turns in degrees): beyond it the arithmetic of poses loses every digit that matters."""

MIN_FRAME_TIME = 1e-6
MAX_FRAME_TIME = 3600.0
"""Frame time in seconds: from a million frames per second to one frame an hour."""

MAX_NUMBER_CHARS = 400
"""Characters of one OFFSET, End Site or Frame Time number (real files use at most 25; a double
written positionally, as the writer does, takes at most 330)."""

MAX_ROW_BYTES_PER_VALUE = MAX_NUMBER_CHARS + 1
"""A motion row holds at most this many bytes per channel, plus ROW_SLACK_BYTES."""

ROW_SLACK_BYTES = 1024

MAX_HEADER_LINE_BYTES = 1024
"""A `Frames:` or `Frame Time:` line."""

MAX_WRITTEN_VALUE_CHARS = 24
"""Characters of one motion value the writer writes: ±1e9 with up to 12 decimals, else a
double's shortest exact form (at most 24 characters). With it every row fits
MAX_ROW_BYTES_PER_VALUE and the largest clip's text fits MAX_BVH_BYTES."""

WRITTEN_HIERARCHY_CHECK_BYTES = 4 * 1024 * 1024
"""A hierarchy of more bytes than this is also measured as the writer would write it (indented,
every OFFSET and CHANNELS line present, names in UTF-8), which must be within
MAX_HIERARCHY_BYTES too; a smaller one always is (at most twice its bytes, for names read as
latin-1, plus 600 bytes a joint and End Site)."""

# ----------------------------------------------------------------------------- constraint sets
MAX_JSON_BYTES = 16 * 1024 * 1024
"""A constraint-set file (16 MiB; a foot-contact set for a 100,000-frame clip is about 0.5 MB)."""

MAX_JSON_DEPTH = 64
"""Arrays and objects nested in one another (a v1 document needs 6)."""

MAX_JSON_ITEMS = 100_000
"""Items of one JSON array, members of one JSON object."""

MAX_JSON_STRING_CHARS = 65_536
"""Characters of one JSON string (a value or a key)."""

MAX_CONSTRAINTS = 1_000
"""Constraints of one set (real sets hold a few; the solve's cost grows faster than their
number: 1,000 active on 40 frames take 12 s, 100 take 0.4 s)."""

MAX_RECRUIT_NAMES = 1_000
"""Joint names in one constraint's `recruit` list ("root" or N recruit whole chains)."""

MAX_JSON_NUMBER = 1.7976931348623157e308
"""Every JSON number must be a finite double (integers beyond it are refused unconverted)."""

MAX_JSON_INTEGER_DIGITS = 309
"""Digits of a JSON integer literal: the largest finite double has 309."""

MAX_INTEGER_FIELD = 2**53
"""`priority` and `recruit` N: JSON integers up to 2^53 (exact in every JSON reader)."""

MAX_ABS_SET_NUMBER = 1e9
"""|x| of every timing (seconds), joint limit (degrees) and length (the set's unit) of a set."""

MAX_FIGURE_REACHES = 1_000.0
"""Lengths of a set bound to a clip (targets, offsets), in clip units, lie within this many
times the clip's reach: its figure size plus the largest root offset or position channel."""
