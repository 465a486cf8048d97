"""Clip files: the BVH reader and writer, atomic writes, length units and up axis."""
