"""Dataclass arguments that also accept a dict of their fields, with clear errors at the edge."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TypeVar

Config = TypeVar("Config")


def coerce(value: object, kind: type[Config], name: str) -> Config | None:
    """A dataclass argument given as itself, None, or a dict of its fields (unknown keys raise
    a TypeError naming the fields there are)."""
    if value is None or isinstance(value, kind):
        return value
    if isinstance(value, dict):
        fields = {f.name for f in dataclasses.fields(kind)}  # type: ignore[arg-type]
        unknown = sorted(set(value) - fields)
        if unknown:
            raise TypeError(f"{name}: unknown field(s) {unknown}; {kind.__name__} has "
                            f"{sorted(fields)}")
        return kind(**value)
    raise TypeError(f"{name} must be a {kind.__name__}, a dict of its fields or None, "
                    f"got {type(value).__name__}")


def interval(value: object, name: str, low: float = 0.0, high: float = math.inf,
             ) -> tuple[float, float]:
    """``value`` as a range ``(lo, hi)`` with ``low <= lo <= hi <= high`` (a list works too);
    ValueError naming ``name`` otherwise."""
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"{name} must be a range (low, high), got {value!r}")
    lo, hi = (float(v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi) and low <= lo <= hi <= high):
        raise ValueError(f"{name} must satisfy {low:g} <= low <= high <= {high:g}, "
                         f"got ({lo:g}, {hi:g})")
    return lo, hi
