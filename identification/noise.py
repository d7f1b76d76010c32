"""The measurement noise model: independent Gaussian errors on x, y (m) and phi (rad)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .se2 import FloatArray


@dataclass(frozen=True)
class NoiseModel:
    """Standard deviations of the relative-pose measurement: position (m) and angle (rad)."""

    position: float
    angle: float

    def __post_init__(self) -> None:
        for name, value in (("position", self.position), ("angle", self.angle)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"noise {name} std must be positive and finite, got {value}")

    def weights(self) -> FloatArray:
        """Whitening weights for (x, y, phi) residuals."""
        return np.array([1.0 / self.position, 1.0 / self.position, 1.0 / self.angle])

    @classmethod
    def parse(cls, value: NoiseModel | ArrayLike | None) -> NoiseModel | None:
        """Accept None, a NoiseModel, one number (m and rad alike) or a (position, angle) pair."""
        if value is None or isinstance(value, NoiseModel):
            return value
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.size == 1:
            return cls(float(arr[0]), float(arr[0]))
        if arr.size == 2:
            return cls(float(arr[0]), float(arr[1]))
        raise ValueError(f"noise must be one number or (position m, angle rad), got {value!r}")
