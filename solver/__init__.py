"""DefMove's solver: BVH clips, skeletons, kinematics, constraint sets and prioritized IK.

Pure numpy/scipy. Nothing in this package imports Qt, OpenGL or the editor.
"""

__version__ = "0.1.0"
