"""The prioritized IK: kinematics and Jacobians in channel space, the priority step, joint limits,
and the solve of a whole clip."""
