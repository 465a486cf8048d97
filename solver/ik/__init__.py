"""The prioritized IK: the prepared problem, the compiled per-frame kernels (FK, Jacobians, the
priority step, joint limits), runs of frames by continuation, the smoothness metric."""
