"""The Box action stable-baselines3 supports (SB3 has no Dict actions).

The environment SB3 trains and evaluates on is
:func:`kinexplore.agents.training.train_env.make_training_env`, which adds this wrapper, the flat
scaled observation and the training-only reward terms."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from ..constants import N_JOINTS

BOX_SIZE = 2 * N_JOINTS
"""Values of the Box action: a PAS flag, then a move, for every joint."""


class BoxActionWrapper(gym.ActionWrapper):
    """Action ``Box(-1, 1, (8,))``: the first four values > 0 select PAS joints, the last four
    are the moves."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = spaces.Box(-1.0, 1.0, (BOX_SIZE,), np.float32)

    def action(self, action: ArrayLike) -> dict[str, np.ndarray]:
        return box_to_dict(action)


def box_to_dict(action: ArrayLike) -> dict[str, np.ndarray]:
    """The environments' Dict action from a Box(8) one: values > 0 in the first four select
    PAS joints, the last four are the moves."""
    a = np.asarray(action, dtype=float).reshape(-1)
    if a.size != BOX_SIZE:
        raise ValueError(f"expected {BOX_SIZE} action values, got {a.size}")
    return {"pas": (a[:N_JOINTS] > 0).astype(np.int8), "move": a[N_JOINTS:].astype(np.float32)}

