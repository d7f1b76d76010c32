"""The floor: valid random partitions and random smooth moves, then the usual identification."""

from __future__ import annotations

import numpy as np

from ..constants import N_JOINTS
from .base import ScriptedAgent, make_action

HOLD_STEPS = (10, 40)
"""A random partition is kept for a random number of steps in this range."""


class RandomAgent(ScriptedAgent):
    """Every so often draws a random PAS (1 to 3 joints: never all four, which locks the chain)
    and a random move for it; identifies with structure selection over all candidates."""

    name = "random"

    def reset(self) -> None:
        super().reset()
        self._left = 0
        self._pas = np.zeros(N_JOINTS, dtype=np.int8)
        self._move = np.zeros(N_JOINTS)

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        if self._left <= 0:
            size = int(self.rng.integers(1, N_JOINTS))
            self._pas = np.zeros(N_JOINTS, dtype=np.int8)
            self._pas[self.rng.choice(N_JOINTS, size, replace=False)] = 1
            self._move = self.rng.uniform(-1.0, 1.0, N_JOINTS)
            self._left = int(self.rng.integers(*HOLD_STEPS))
        self._left -= 1
        return make_action(self._pas, self._move * self._pas)
