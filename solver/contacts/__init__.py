"""Foot contacts: detect them and plant the feet (../shared/specs/foot-contacts.md)."""

from solver.contacts.detect import (
    Contact,
    Detection,
    FootPoint,
    NoFootError,
    detect_contacts,
    foot_points,
)
from solver.contacts.plant import drift, drift_report, plant_set, with_plant

__all__ = [
    "Contact",
    "Detection",
    "FootPoint",
    "NoFootError",
    "detect_contacts",
    "drift",
    "drift_report",
    "foot_points",
    "plant_set",
    "with_plant",
]
