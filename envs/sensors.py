"""Sensor noise and disturbance settings; every random draw comes from the env's generator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import PARAM_SLOTS
from ..identification.se2 import FloatArray

VISION_LENGTHS = (0.02, 0.3)
"""Range (m) from which a vision reading of a length slot the object does not have is drawn:
the random linkages' offsets and link lengths."""


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the joint sensors.

    position : joint encoder noise (rad).  velocity : rate noise (rad/s).  effort : torque
    sensor noise (N m).
    """

    position: float = 1e-4
    velocity: float = 1e-3
    effort: float = 0.02

    def measure(self, rng: np.random.Generator, pos: FloatArray, vel: FloatArray,
                effort: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The joint positions (rad), rates (rad/s) and torques (N m) as the sensors read
        them."""
        n = len(pos)
        return (pos + rng.normal(0.0, self.position, n), vel + rng.normal(0.0, self.velocity, n),
                effort + rng.normal(0.0, self.effort, n))


@dataclass(frozen=True)
class Disturbance:
    """Random pushes on the object, redrawn each step: force (N) and torque (N m) std.

    Each step delivers one impulse (force times the control period) to each object link, as a
    force during the step's first substep so that the joints carry it from the start.
    """

    force: float = 0.3
    torque: float = 0.02

    def draw(self, rng: np.random.Generator, n_bodies: int, period: float) -> np.ndarray:
        scale = np.array([self.force, self.force, self.torque]) * period
        return rng.normal(0.0, 1.0, (n_bodies, 3)) * scale


NOISY_SENSORS = SensorNoise(position=3e-4, velocity=3e-3, effort=0.06)
"""The noisier sensors of the hard tier: three times every default std (an encoder noise of
0.3 mrad, about the step of a 14-bit encoder, instead of 0.1 mrad).  The identifier's pose
noise scales with the encoder's, so a constant needs about nine times as many equally
exciting samples to reach the same std."""


def vision_reading(rng: np.random.Generator, truth: dict[str, float],
                   noise: tuple[float, float]) -> dict[str, float]:
    """A coarse vision reading of every constant slot of :data:`PARAM_SLOTS`: the object's own
    constants (``truth``, by name) and, for slots it does not have, a random value (an angle in
    [-pi, pi), a length in :data:`VISION_LENGTHS`), each with Gaussian ``noise`` (length m,
    angle rad) added."""
    reading = {}
    for name in PARAM_SLOTS:
        angle = name.startswith("theta")
        std = noise[1] if angle else noise[0]
        if name in truth:
            value = truth[name]
        else:
            value = rng.uniform(-np.pi, np.pi) if angle else rng.uniform(*VISION_LENGTHS)
        reading[name] = float(value + rng.normal(0.0, std))
    return reading
