"""Data for `solver.names.hanim`: the ISO/IEC 19774 joint names and the BVH naming-family tables.

Sources of the H-Anim names
---------------------------
- 2.0 names (ISO/IEC 19774-1:2019, HAnim 2.0): the `hanimJointNameValues` enumeration of the X3D 4
  object model (the list X3D tools validate HAnimJoint names against), in its order.
- 1.1 names and their 2.0 successors: the H-Anim 1.1 joint list (``HumanoidRoot``, ``l_ankle``,
  ``l_wrist``, ``l_thumb1``, ``l_index0`` ...) and the 1.1 -> 2.0 renames used by the Web3D HAnim
  converters (``HumanoidRoot`` -> ``humanoid_root``, ``l_ankle`` -> ``l_talocrural``, ``l_wrist``
  -> ``l_radiocarpal``, ``l_thumbN`` / ``l_indexN`` ... -> carpometacarpal, metacarpophalangeal and
  interphalangeal joints). NOT verified against the normative text: the three 1.1 mid-foot joints
  (``l_subtalar`` -> ``l_talocalcaneonavicular``, ``l_midtarsal`` -> ``l_transversetarsal``,
  ``l_metatarsal`` -> ``l_metatarsophalangeal_2``) follow the anatomy of the joint each 1.1 name
  sits at (subtalar, midtarsal = transverse tarsal, ball of the foot); one public converter maps
  them differently.

Family tables
-------------
Keys are *normalised* names (see `solver.names.hanim.normalize_name`: known prefixes stripped, lower
case, separators removed). A value is a 2.0 name, None (a joint the family has that has no H-Anim
counterpart, or whose counterpart is unclear; it still counts as evidence for the family), or a
`Chain` role for spine and neck joints, which are named by their count (see SPINE_NAMES).
"""

from __future__ import annotations

from dataclasses import dataclass

HANIM_2_0_NAMES: tuple[str, ...] = (
    "humanoid_root",
    "sacroiliac",
    *(
        f"{s}_{j}"
        for s in "lr"
        for j in (
            "hip",
            "knee",
            "talocrural",
            "talocalcaneonavicular",
            "cuneonavicular_1",
            "tarsometatarsal_1",
            "metatarsophalangeal_1",
            "tarsal_interphalangeal_1",
            "cuneonavicular_2",
            "tarsometatarsal_2",
            "metatarsophalangeal_2",
            "tarsal_proximal_interphalangeal_2",
            "tarsal_distal_interphalangeal_2",
            "cuneonavicular_3",
            "tarsometatarsal_3",
            "metatarsophalangeal_3",
            "tarsal_proximal_interphalangeal_3",
            "tarsal_distal_interphalangeal_3",
            "calcaneocuboid",
            "transversetarsal",
            "tarsometatarsal_4",
            "metatarsophalangeal_4",
            "tarsal_proximal_interphalangeal_4",
            "tarsal_distal_interphalangeal_4",
            "tarsometatarsal_5",
            "metatarsophalangeal_5",
            "tarsal_proximal_interphalangeal_5",
            "tarsal_distal_interphalangeal_5",
        )
    ),
    *(f"vl{i}" for i in range(5, 0, -1)),
    *(f"vt{i}" for i in range(12, 0, -1)),
    *(f"vc{i}" for i in range(7, 0, -1)),
    "skullbase",
    "l_eyelid_joint",
    "r_eyelid_joint",
    "l_eyeball_joint",
    "r_eyeball_joint",
    "l_eyebrow_joint",
    "r_eyebrow_joint",
    "temporomandibular",
    *(
        f"{s}_{j}"
        for s in "lr"
        for j in (
            "sternoclavicular",
            "acromioclavicular",
            "shoulder",
            "elbow",
            "radiocarpal",
            "midcarpal_1",
            "carpometacarpal_1",
            "metacarpophalangeal_1",
            "carpal_interphalangeal_1",
            "midcarpal_2",
            "carpometacarpal_2",
            "metacarpophalangeal_2",
            "carpal_proximal_interphalangeal_2",
            "carpal_distal_interphalangeal_2",
            "midcarpal_3",
            "carpometacarpal_3",
            "metacarpophalangeal_3",
            "carpal_proximal_interphalangeal_3",
            "carpal_distal_interphalangeal_3",
            "midcarpal_4_5",
            "carpometacarpal_4",
            "metacarpophalangeal_4",
            "carpal_proximal_interphalangeal_4",
            "carpal_distal_interphalangeal_4",
            "carpometacarpal_5",
            "metacarpophalangeal_5",
            "carpal_proximal_interphalangeal_5",
            "carpal_distal_interphalangeal_5",
        )
    ),
)

# Fingers in 2.0, per digit (1 thumb .. 5 little): (base, knuckle, middle, tip-side) joints.
_FINGER_NUMBERS = {"thumb": 1, "index": 2, "middle": 3, "ring": 4, "pinky": 5}


def _finger_2_0(side: str, digit: int, segment: int) -> str | None:
    """2.0 joint of finger `digit` (1..5) at `segment` 0 (carpometacarpal) .. 3 (distal IP).

    The thumb has no middle phalanx: its segments 1, 2 are metacarpophalangeal and interphalangeal.
    """
    if digit == 1:
        names = ("carpometacarpal_1", "metacarpophalangeal_1", "carpal_interphalangeal_1")
    else:
        names = (
            f"carpometacarpal_{digit}",
            f"metacarpophalangeal_{digit}",
            f"carpal_proximal_interphalangeal_{digit}",
            f"carpal_distal_interphalangeal_{digit}",
        )
    return f"{side}_{names[segment]}" if segment < len(names) else None


def _finger(side: str, digit: int, segment: int) -> str:
    name = _finger_2_0(side, digit, segment)
    if name is None:  # a bug in the tables below, not bad input
        raise LookupError(f"no 2.0 joint for digit {digit} segment {segment}")
    return name


def _build_1_1_to_2_0() -> dict[str, str]:
    table = {"HumanoidRoot": "humanoid_root", "sacroiliac": "sacroiliac"}
    for s in "lr":
        table |= {
            f"{s}_hip": f"{s}_hip",
            f"{s}_knee": f"{s}_knee",
            f"{s}_ankle": f"{s}_talocrural",
            f"{s}_subtalar": f"{s}_talocalcaneonavicular",
            f"{s}_midtarsal": f"{s}_transversetarsal",
            f"{s}_metatarsal": f"{s}_metatarsophalangeal_2",
        }
    table |= {f"vl{i}": f"vl{i}" for i in range(5, 0, -1)}
    table |= {f"vt{i}": f"vt{i}" for i in range(12, 0, -1)}
    table |= {f"vc{i}": f"vc{i}" for i in range(7, 0, -1)}
    table["skullbase"] = "skullbase"
    for s in "lr":
        for part in ("eyelid", "eyeball", "eyebrow"):
            table[f"{s}_{part}_joint"] = f"{s}_{part}_joint"
    table["temporomandibular"] = "temporomandibular"
    for s in "lr":
        for j in ("sternoclavicular", "acromioclavicular", "shoulder", "elbow"):
            table[f"{s}_{j}"] = f"{s}_{j}"
        table[f"{s}_wrist"] = f"{s}_radiocarpal"
        # 1.1 numbers the thumb 1..3 (base first) and the other fingers 0..3 (0 = in the palm).
        for k in (1, 2, 3):
            table[f"{s}_thumb{k}"] = _finger(s, 1, k - 1)
        for finger in ("index", "middle", "ring", "pinky"):
            for k in (0, 1, 2, 3):
                table[f"{s}_{finger}{k}"] = _finger(s, _FINGER_NUMBERS[finger], k)
    return table


HANIM_1_1_TO_2_0: dict[str, str] = _build_1_1_to_2_0()


@dataclass(frozen=True)
class Chain:
    """A spine or neck joint: named from its rank along the chain and the chain's length."""

    kind: str  # "spine" or "neck"
    rank: int  # order along the chain, pelvis side first


# Spine joints (between the pelvis and the neck, pelvis side first), by how many there are. Rule:
# the lowest is vl5 (lumbosacral), the top one -- the chest joint that carries the clavicles and
# the neck -- is always vt10, so a constraint on "vt10" means "the chest" on every skeleton; the
# ones in between take lumbar names bottom-up. More than 6 spine joints: the extra ones get None.
SPINE_NAMES: dict[int, tuple[str, ...]] = {
    1: ("vl5",),
    2: ("vl5", "vt10"),
    3: ("vl5", "vl1", "vt10"),
    4: ("vl5", "vl3", "vl1", "vt10"),
    5: ("vl5", "vl3", "vl1", "vt12", "vt10"),
    6: ("vl5", "vl4", "vl3", "vl1", "vt12", "vt10"),
}
# Neck joints (below the head, chest side first): one neck joint is vc4 (mid-neck); with two,
# the lower one is the neck base vc7; a third, upper one is vc2.
NECK_NAMES: dict[int, tuple[str, ...]] = {
    1: ("vc4",),
    2: ("vc7", "vc4"),
    3: ("vc7", "vc4", "vc2"),
}

Value = str | None | Chain

_SIDES_WORD = (("left", "l"), ("right", "r"))  # LeftArm
_SIDES_LETTER = (("l", "l"), ("r", "r"))  # LHipJoint, lShldr, Bip01 L Thigh, UpperArm_L


def _sided(
    templates: dict[str, str | None], sides: tuple[tuple[str, str], ...]
) -> dict[str, Value]:
    """Expand ``{S}`` (the family's side spelling) and ``{s}`` (H-Anim l/r) for both sides."""
    out: dict[str, Value] = {}
    for spelled, s in sides:
        for key, value in templates.items():
            out[key.format(S=spelled)] = None if value is None else value.format(s=s)
    return out


def _spine(*keys: str) -> dict[str, Value]:
    return {k: Chain("spine", i) for i, k in enumerate(keys)}


def _neck(*keys: str) -> dict[str, Value]:
    return {k: Chain("neck", i) for i, k in enumerate(keys)}


def _fingers(
    prefix: str,
    numbering: dict[int, int],
    thumb_numbering: dict[int, int],
    words: dict[str, int] = _FINGER_NUMBERS,
) -> dict[str, str | None]:
    """Finger templates ``{S}<prefix><finger word><n>`` (`words` maps a finger word to its digit).

    `numbering` maps the family's segment number to the H-Anim segment (0 carpometacarpal, 1 MCP,
    2 PIP, 3 DIP) for the four fingers, `thumb_numbering` for the thumb (0 CMC, 1 MCP, 2 IP);
    numbers 1..4 not listed are tip helpers and map to None.
    """
    out: dict[str, str | None] = {}
    for word, digit in words.items():
        nums = thumb_numbering if digit == 1 else numbering
        for n in range(5):
            key = "{S}" + f"{prefix}{word}{n}"
            if n in nums:
                out[key] = _finger_2_0("{s}", digit, nums[n])
            elif n >= 1:
                out[key] = None
    return out


# --- Mixamo / HumanIK / LaFAN1 core: LeftShoulder is the clavicle, LeftArm the shoulder. ---------
_MIXAMO_SIDED = {
    "{S}upleg": "{s}_hip",
    "{S}leg": "{s}_knee",
    "{S}foot": "{s}_talocrural",
    "{S}toebase": "{s}_metatarsophalangeal_2",
    "{S}shoulder": "{s}_sternoclavicular",
    "{S}arm": "{s}_shoulder",
    "{S}forearm": "{s}_elbow",
    "{S}hand": "{s}_radiocarpal",
    "{S}eye": "{s}_eyeball_joint",
}
# Mixamo fingers: Thumb1 is the thumb's base (CMC), Index1 the knuckle (MCP); *4 are tip helpers.
_MIXAMO_FINGERS = _fingers("hand", {1: 1, 2: 2, 3: 3}, {1: 0, 2: 1, 3: 2})
_MIXAMO_CORE: dict[str, Value] = {
    "hips": "humanoid_root",
    "head": "skullbase",
    **_spine("spine", *(f"spine{i}" for i in range(1, 10))),
    **_neck("neck", "neck1", "neck2"),
    **_sided(_MIXAMO_SIDED | _MIXAMO_FINGERS, _SIDES_WORD),
}

MIXAMO: dict[str, Value] = dict(_MIXAMO_CORE)

# LaFAN1 (Ubisoft) and its "resolved" Geno skeleton: Mixamo words without prefix, LeftToe in the
# original dataset, and *End helper joints at every limb end (no H-Anim counterpart).
LAFAN: dict[str, Value] = {
    **_MIXAMO_CORE,
    "headend": None,
    **_sided(
        {
            "{S}toe": "{s}_metatarsophalangeal_2",
            "{S}toebaseend": None,
            "{S}legend": None,
            "{S}uplegend": None,
            "{S}armend": None,
            "{S}forearmend": None,
        },
        _SIDES_WORD,
    ),
}

# CMU (cgspeed MotionBuilder-friendly release, also fairmotion/PFNN): Mixamo words plus
# LHipJoint (pelvis-to-hip bone, rotates about the pelvis centre), LowerBack, and a hand whose
# finger joints stand for all fingers or sit at the wrist: no clear H-Anim counterpart (PFNN's
# LeftHandIndex1 in LFingers' place keeps its Mixamo meaning, the index knuckle).
CMU: dict[str, Value] = {
    **{k: v for k, v in _MIXAMO_CORE.items() if not isinstance(v, Chain)},
    **_spine("lowerback", "spine", "spine1", "spine2"),
    **_neck("neck", "neck1", "neck2"),
    **_sided({"{S}hipjoint": None, "{S}fingers": None, "{S}thumb": None}, _SIDES_LETTER),
    **_sided({"{S}fingerbase": None}, _SIDES_WORD),
}

# Biovision / MotionBuilder "classic": LeftCollar is the clavicle, LeftShoulder the shoulder.
_BIOVISION_SIDED = {
    "{S}collar": "{s}_sternoclavicular",
    "{S}shoulder": "{s}_shoulder",
    "{S}elbow": "{s}_elbow",
    "{S}wrist": "{s}_radiocarpal",
    "{S}hip": "{s}_hip",
    "{S}knee": "{s}_knee",
    "{S}ankle": "{s}_talocrural",
    "{S}toe": "{s}_metatarsophalangeal_2",
    "{S}eye": "{s}_eyeball_joint",
}
BIOVISION: dict[str, Value] = {
    "hips": "humanoid_root",
    "head": "skullbase",
    **_spine("abdomen", "spine", "chest", "chest1", "chest2", "chest3", "chest4"),
    **_neck("neck", "neck1", "neck2"),
    **_sided(_BIOVISION_SIDED, _SIDES_WORD),
}

# CMU, cgspeed 3ds-Max-friendly release (bvh11, AnimatedDrawings): Biovision words on the CMU
# skeleton -- LHipJoint, lowerback, lowerneck, lhand (the palm, like LeftFingerBase), LFingers.
CMU_MAX: dict[str, Value] = {
    **{k: v for k, v in BIOVISION.items() if not isinstance(v, Chain)},
    **_spine("lowerback", "chest", "chest2", "chest3"),
    **_neck("lowerneck", "neck", "neck1"),
    **_sided(
        {"{S}hipjoint": None, "{S}hand": None, "{S}fingers": None, "{S}thumb": None},
        _SIDES_LETTER,
    ),
}

# Bandai-Namco Research Motion dataset: joint_Root is a floor-level trajectory joint above the
# pelvis (no H-Anim counterpart); Hips is the pelvis; sides are _L / _R suffixes.
BANDAI: dict[str, Value] = {
    "jointroot": None,
    "hips": "humanoid_root",
    "head": "skullbase",
    **_spine("spine", "chest", "upperchest"),
    **_neck("neck"),
    **_sided(
        {
            "shoulder{S}": "{s}_sternoclavicular",
            "upperarm{S}": "{s}_shoulder",
            "lowerarm{S}": "{s}_elbow",
            "hand{S}": "{s}_radiocarpal",
            "upperleg{S}": "{s}_hip",
            "lowerleg{S}": "{s}_knee",
            "foot{S}": "{s}_talocrural",
            "toes{S}": "{s}_metatarsophalangeal_2",
        },
        _SIDES_LETTER,
    ),
}

# Poser / Daz (and cgspeed's Daz-friendly CMU release): lButtock is the pelvis-to-hip bone
# (no counterpart), lThigh the hip; fingers lThumb1..3 (1 = base, CMC), lIndex1..3 (1 = MCP).
POSER: dict[str, Value] = {
    "hip": "humanoid_root",
    "pelvis": "sacroiliac",
    "head": "skullbase",
    **_spine(
        "abdomen", "abdomenlower", "abdomenupper", "abdomen2", "chest", "chestlower", "chestupper"
    ),
    **_neck("neck", "necklower", "neckupper"),
    "lefteye": "l_eyeball_joint",
    "righteye": "r_eyeball_joint",
    **_sided(
        {
            "{S}buttock": None,
            "{S}thigh": "{s}_hip",
            "{S}thighbend": "{s}_hip",
            "{S}thightwist": None,
            "{S}shin": "{s}_knee",
            "{S}foot": "{s}_talocrural",
            "{S}toe": "{s}_metatarsophalangeal_2",
            "{S}collar": "{s}_sternoclavicular",
            "{S}shldr": "{s}_shoulder",
            "{S}shldrbend": "{s}_shoulder",
            "{S}shldrtwist": None,
            "{S}forearm": "{s}_elbow",
            "{S}forearmbend": "{s}_elbow",
            "{S}forearmtwist": None,
            "{S}hand": "{s}_radiocarpal",
            "{S}eye": "{s}_eyeball_joint",
            **_fingers("", {1: 1, 2: 2, 3: 3}, {1: 0, 2: 1, 3: 2}),
            **_fingers("", {1: 1, 2: 2, 3: 3}, {}, {"mid": 3}),  # Daz spells the middle "Mid"
        },
        _SIDES_LETTER,
    ),
}

# 3ds Max Biped: "Bip01" (centre of mass, at the pelvis) is the root, "Bip01 Pelvis" the pelvis;
# fingers Finger0 (thumb) .. Finger4 (little), segments FingerN (base) FingerN1 FingerN2;
# *Nub are tip helpers. Keys are after the "Bip01 " prefix is stripped.


def _biped_fingers() -> dict[str, str | None]:
    """Finger0 is the thumb (Finger0 CMC, Finger01 MCP, Finger02 IP); FingerN (N = 1..4) are
    index..little (FingerN MCP, FingerN1 PIP, FingerN2 DIP); FingerNNub are tip helpers."""
    out: dict[str, str | None] = {}
    for digit in range(5):
        for seg, suffix in enumerate(("", "1", "2")):
            out[f"{{S}}finger{digit}{suffix}"] = _finger(
                "{s}", digit + 1, seg if digit == 0 else seg + 1
            )
        out[f"{{S}}finger{digit}nub"] = None
    return out


BIPED: dict[str, Value] = {
    "bip01": "humanoid_root",
    "pelvis": "sacroiliac",
    "head": "skullbase",
    "headnub": None,
    "footsteps": None,
    **_spine("spine", *(f"spine{i}" for i in range(1, 10))),
    **_neck("neck", "neck1", "neck2"),
    **_sided(
        {
            "{S}thigh": "{s}_hip",
            "{S}calf": "{s}_knee",
            "{S}foot": "{s}_talocrural",
            "{S}toe0": "{s}_metatarsophalangeal_2",
            "{S}toe0nub": None,
            "{S}clavicle": "{s}_sternoclavicular",
            "{S}upperarm": "{s}_shoulder",
            "{S}forearm": "{s}_elbow",
            "{S}hand": "{s}_radiocarpal",
            **_biped_fingers(),
        },
        _SIDES_LETTER,
    ),
}

# Families in tie-break order: when two tables explain the same number of names, the earlier
# wins (Biovision before CMU-Max: a Biovision file matches both; Mixamo before CMU and LaFAN,
# which only win with their own extra names).
FAMILY_TABLES: tuple[tuple[str, str, dict[str, Value]], ...] = (
    # (public family name, table id, table)
    ("bandai", "bandai", BANDAI),
    ("poser", "poser", POSER),
    ("biped", "biped", BIPED),
    ("biovision", "biovision", BIOVISION),
    ("cmu", "cmu_max", CMU_MAX),
    ("mixamo", "mixamo", MIXAMO),
    ("cmu", "cmu", CMU),
    ("lafan", "lafan", LAFAN),
)
