"""Which pose samples the online identifier keeps, and the growing arrays it keeps them in."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..scoring import ANGLE_LEVER
from ..se2 import FloatArray

MIN_SAMPLES = 12
"""Samples before the first fit: fewer cannot tell a two-joint chain's 5 constants and 2
joint variables per sample (3 l > 5 + 2 l needs l > 5) with any margin."""

MIN_MOTION = 5e-4
"""A sample is kept only if the pose moved this much since the last kept one (m; angles
through the angle lever): five times the pose noise of the default encoders, so a still chain
adds no samples, only cost."""

MIN_JOINT_MOTION = 1e-3
"""A sample is kept only if some arm joint moved this much (rad) since the last kept one: ten
times the default encoder noise."""


class Rows:
    """A growing array of rows of one shape (amortized O(1) append, views without copies)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self._data = np.zeros((64, *shape))
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def append(self, row: ArrayLike) -> None:
        if self._n == len(self._data):
            self._data = np.concatenate([self._data, np.zeros_like(self._data)])
        self._data[self._n] = row
        self._n += 1

    def view(self) -> FloatArray:
        return self._data[: self._n]


def moved(z: FloatArray, last: FloatArray, min_motion: float,
          angle_lever: float = ANGLE_LEVER) -> bool:
    """Whether pose z differs from ``last`` by more than ``min_motion`` (m; angles through
    ``angle_lever`` m/rad)."""
    d = math.hypot(z[0] - last[0], z[1] - last[1])
    dphi = abs((z[2] - last[2] + math.pi) % (2 * math.pi) - math.pi)
    return max(d, angle_lever * dphi) > min_motion


class PoseSamples:
    """Relative poses kept when they moved by ``min_motion`` (m, or rad times ``angle_lever``
    metres per radian) since the last kept one: what an agent keeps to design its moves."""

    def __init__(self, min_motion: float = MIN_MOTION, angle_lever: float = ANGLE_LEVER) -> None:
        self.min_motion = float(min_motion)
        self.angle_lever = float(angle_lever)
        self.samples: list[FloatArray] = []

    def __len__(self) -> int:
        return len(self.samples)

    def add(self, z: FloatArray) -> bool:
        """Keep ``z`` if it moved; True if kept."""
        z = np.asarray(z, dtype=float)
        if self.samples and not moved(z, self.samples[-1], self.min_motion, self.angle_lever):
            return False
        self.samples.append(z.copy())
        return True
