"""A name that nothing else uses yet, made by numbering the wanted one."""

from __future__ import annotations

from collections.abc import Container


def unused_name(base: str, taken: Container[str], separator: str, first: int) -> str:
    """`base` when `taken` lacks it, else `f"{base}{separator}{n}"` for the smallest n from
    `first` up that `taken` lacks (`("arm", {"arm"}, " ", 2)` gives "arm 2")."""
    if base not in taken:
        return base
    n = first
    while f"{base}{separator}{n}" in taken:
        n += 1
    return f"{base}{separator}{n}"
