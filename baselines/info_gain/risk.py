"""The info-gain explorer's risk bound: efforts predicted one step ahead against a margin
learned online from the object's response (see :mod:`kinexplore.baselines.info_gain`)."""

from __future__ import annotations

import numpy as np

from ..contract import Observation

EFFORT_SMOOTHING = 0.5
"""Weight of the newest effort rise in the smoothed trend."""

HEADROOM = 1.0
"""Initial headroom of the effort margin above free motion's effort level, as a fraction of
the strain effort (so that the first margin is the strain effort itself)."""

HEADROOM_SHRINK = 0.8
"""Factor on the headroom after each stall (the object pushed back)."""

HEADROOM_RECOVERY = 1.02
"""Factor per free step by which the headroom recovers towards its initial value."""

STALL_FRACTION = 0.5
"""A strain is a stall (the object resists) when the pushing primary joints move at less
than this fraction of their commanded speed."""

MIN_HEADROOM = 0.5
"""Least headroom (fraction of the strain effort): below it, effort noise alone would trip."""

SPEED_DROP = 0.6
"""Factor on the speed scale after a back-off."""

SPEED_RECOVERY = 1.05
"""Factor per free step by which the speed scale recovers towards 1."""

MIN_SPEED = 0.3
"""Least speed scale after back-offs."""

TREND_STEPS = 2.0
"""Steps ahead the effort is extrapolated along its trend."""


class RiskGovernor:
    """Predicts the primary joints' effort one step ahead from its level and trend and backs
    off when it would cross a margin learned from the object's response (module docstring)."""

    def __init__(self, strain_effort: float, max_speed: float) -> None:
        self.strain = strain_effort
        self.max_speed = max_speed
        self.headroom = HEADROOM * strain_effort
        self.free_level = 0.0
        self.last = 0.0
        self.trend = 0.0
        self.speed = 1.0
        self.events = 0

    @property
    def margin(self) -> float:
        return min(self.strain, self.free_level + self.headroom)

    def update(self, obs: Observation, pas: np.ndarray, move: np.ndarray) -> str:
        """Take this step's efforts under the primary flags ``pas`` and the normalized
        ``move`` that was commanded: ``""`` while the motion is free, ``"fast"`` when the
        predicted effort crosses the margin while the joints still follow their commands
        (the chain's own inertia: slow down), ``"stall"`` when it does so while they fall
        behind (the object resists: back off).  A primary joint already moving against its
        effort is backing off and does not count."""
        effort = np.asarray(obs["joint_effort"], dtype=float)
        pushing = pas.astype(bool) & (move * effort >= 0.0)
        level = float(np.abs(effort)[pushing].max(initial=0.0))
        rise = level - self.last
        self.trend = EFFORT_SMOOTHING * rise + (1 - EFFORT_SMOOTHING) * self.trend
        self.last = level
        predicted = level + TREND_STEPS * max(self.trend, 0.0)
        if predicted <= self.margin:
            self.free_level = 0.9 * self.free_level + 0.1 * level
            self.speed = min(1.0, self.speed * SPEED_RECOVERY)
            self.headroom = min(HEADROOM * self.strain, self.headroom * HEADROOM_RECOVERY)
            return ""
        self.events += 1
        self.speed = max(MIN_SPEED, self.speed * SPEED_DROP)
        self.trend = 0.0
        commanded = np.abs(move[pushing]) * self.max_speed
        actual = np.abs(np.asarray(obs["joint_vel"], dtype=float))[pushing]
        if commanded.size and float(np.sum(actual)) < STALL_FRACTION * float(np.sum(commanded)):
            self.headroom = max(MIN_HEADROOM * self.strain, self.headroom * HEADROOM_SHRINK)
            return "stall"
        return "fast"
