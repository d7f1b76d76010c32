"""The learned agents' view of an observation: flattened as ``FlattenObservation`` does, then
scaled affinely from the space's declared bounds to [-1, 1] (stateless, so a saved model needs
no running statistics)."""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ...envs.spaces import dict_box, dict_space, observation_space


def dict_space_of(env: gym.Env) -> dict[str, Any]:
    """What rebuilds the env's Dict observation space without the env (saved with a model)."""
    space = dict_space(env.unwrapped.observation_space)
    return {"n_candidates": int(dict_box(space, "structure_probs").shape[0]),
            "max_effort": float(dict_box(space, "joint_effort").high[0])}


def rebuild_dict_space(spec: dict[str, Any]) -> spaces.Dict:
    return observation_space(int(spec["n_candidates"]), float(spec["max_effort"]))


class ObservationScaler:
    """Dict observation -> flat float32 vector in [-1, 1]."""

    def __init__(self, dict_space: spaces.Dict) -> None:
        self.dict_space = dict_space
        flat = spaces.flatten_space(dict_space)
        if not isinstance(flat, spaces.Box):
            raise TypeError("the observation space must flatten to a Box")
        self.low = flat.low.astype(np.float64)
        self.span = (flat.high - flat.low).astype(np.float64)
        if not np.all(np.isfinite(self.span)) or np.any(self.span <= 0):
            raise ValueError("every observation bound must be finite to scale it")
        self.space = spaces.Box(-1.0, 1.0, flat.shape, np.float32)

    def scale_flat(self, flat: np.ndarray) -> np.ndarray:
        scaled = 2.0 * (np.asarray(flat, dtype=np.float64) - self.low) / self.span - 1.0
        return np.clip(scaled, -1.0, 1.0).astype(np.float32)

    def __call__(self, obs: dict) -> np.ndarray:
        # a Dict of Boxes flattens to one array
        return self.scale_flat(cast(np.ndarray, spaces.flatten(self.dict_space, obs)))


class ScaledObservation(gym.ObservationWrapper):
    """Applied on top of ``FlattenObservation``: its flat vector scaled to [-1, 1]."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.scaler = ObservationScaler(dict_space(env.unwrapped.observation_space))
        if env.observation_space.shape != self.scaler.space.shape:
            raise ValueError("ScaledObservation expects a FlattenObservation underneath")
        self.observation_space = self.scaler.space

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return self.scaler.scale_flat(observation)
