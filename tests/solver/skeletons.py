"""Hand-made skeletons for the solver tests, written out so a test can see every joint it uses."""

from __future__ import annotations

from solver.skeleton import Joint, Skeleton

POS = ("Xposition", "Yposition", "Zposition")
ZXY = ("Zrotation", "Xrotation", "Yrotation")
XYZ = ("Xrotation", "Yrotation", "Zrotation")


def right_arm_skeleton(
    *,
    forearm_channels: tuple[str, ...] = ZXY,
    hand_end_site: tuple[float, float, float] | None = None,
    shin: bool = False,
) -> Skeleton:
    """Hips (6 channels) -> Spine -> RArm -> RForeArm -> RHand, and Hips -> RThigh.

    What the tests vary: the forearm's channels (a joint lacking one rotation), an End Site on
    the hand, and `shin`, which adds RThigh -> RShin turning about X only.
    """
    hand_sites = () if hand_end_site is None else (hand_end_site,)
    joints = [
        Joint("Hips", -1, (0.0, 90.0, 0.0), POS + ZXY),
        Joint("Spine", 0, (0.0, 10.0, 0.0), ZXY),
        Joint("RArm", 1, (-15.0, 30.0, 0.0), XYZ),
        Joint("RForeArm", 2, (-28.0, 0.0, 0.0), forearm_channels),
        Joint("RHand", 3, (-25.0, 0.0, 0.0), ZXY, hand_sites),
        Joint("RThigh", 0, (-9.0, -5.0, 0.0), ZXY),
    ]
    if shin:
        joints.append(Joint("RShin", 5, (0.0, -42.0, 0.0), ("Xrotation",)))
    return Skeleton(joints)
