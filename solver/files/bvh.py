"""BVH files: `read_bvh` / `parse_bvh` / `read_bvh_bytes` + `parse_bvh_bytes` (reader) and
`format_bvh` / `write_bvh` / `bvh_file_chunks` (writer)."""

from solver.files.bvh_reader import parse_bvh, parse_bvh_bytes, read_bvh, read_bvh_bytes
from solver.files.bvh_writer import bvh_file_chunks, format_bvh, write_bvh

__all__ = [
    "bvh_file_chunks",
    "format_bvh",
    "parse_bvh",
    "parse_bvh_bytes",
    "read_bvh",
    "read_bvh_bytes",
    "write_bvh",
]
