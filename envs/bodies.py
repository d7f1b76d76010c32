"""The parts the world is built of: rigid rods as pymunk bodies, and the records by which
the world checks its constraints' drift and reads its hidden joints' variables."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import pymunk

from ..identification.se2 import FloatArray

MIN_GYRATION_RADIUS = 0.1
"""Smallest radius of gyration (m) of a body about its centre of mass.  A short middle link
between two heavy arm links slows the solver's convergence: with 0.05 m a slide pressed against
its limit by three servos stayed 0.2 mm off its line; with 0.1 m, under 0.1 mm."""

FAR_ANCHOR = 1.0
"""Distance (m) behind a slide's base of the anchor of its damper and travel limit."""

LINE_RADIUS = 1.0e4
"""Radius (m) of the arc a sliding joint's pin holds its anchor on: 0.2 um from a straight
line over 0.12 m of travel."""



def rod_mass_properties(
        segments: list[tuple[FloatArray, FloatArray, float]]) -> tuple[float, FloatArray, float]:
    """Total mass, centre of mass and moment about it of uniform rods (start, end, mass)."""
    total = float(sum(m for _, _, m in segments))
    com = np.asarray(sum(m * (a + b) / 2 for a, b, m in segments) / total, dtype=float)
    moment = 0.0
    for a, b, m in segments:
        length2 = float(np.sum((b - a) ** 2))
        offset2 = float(np.sum(((a + b) / 2 - com) ** 2))
        moment += m * (length2 / 12.0 + offset2)
    # Short links get a floor on their moment so that mass ratios stay solvable.
    return total, com, max(moment, total * MIN_GYRATION_RADIUS**2)


def to_local(frame: FloatArray, point: FloatArray) -> tuple[float, float]:
    """World point to the coordinates of a frame (x, y, heading)."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    dx, dy = point[0] - frame[0], point[1] - frame[1]
    return (c * dx + s * dy, -s * dx + c * dy)


class Check(NamedTuple):
    """One constraint's drift check: ``kind`` is "pivot" (two anchors that must meet), "line"
    (an anchor on the line through two points of body a) or "gear" (a relative angle)."""

    kind: str
    body_a: pymunk.Body
    local_a: Any
    body_b: pymunk.Body
    local_b: Any
    phase: float = 0.0


class RevoluteInfo(NamedTuple):
    """How to read a revolute joint's variable: relative body angle minus ``offset``."""

    offset: float


class SlideInfo(NamedTuple):
    """How to read a sliding joint's variable: the anchor on link j, measured from the base
    point on link j-1 along the unit axis (both local to link j-1)."""

    anchor: tuple[float, float]
    base: tuple[float, float]
    axis: tuple[float, float]

