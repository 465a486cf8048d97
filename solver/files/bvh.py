"""BVH files: `read_bvh` / `parse_bvh` (reader) and `format_bvh` / `write_bvh` (writer)."""

from solver.files.bvh_reader import parse_bvh, read_bvh
from solver.files.bvh_writer import format_bvh, write_bvh

__all__ = ["format_bvh", "parse_bvh", "read_bvh", "write_bvh"]
