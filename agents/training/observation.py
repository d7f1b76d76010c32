"""The Dict observation layout a saved model records, so that scoring rebuilds the
:class:`~kinexplore.envs.wrappers.ObservationScaler` it was trained with (without the env)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium import spaces

from ...envs.spaces import dict_box, dict_space, observation_space


def dict_space_of(env: gym.Env) -> dict[str, Any]:
    """What rebuilds the env's Dict observation space without the env (saved with a model)."""
    space = dict_space(env.unwrapped.observation_space)
    return {"n_candidates": int(dict_box(space, "structure_probs").shape[0]),
            "max_effort": float(dict_box(space, "joint_effort").high[0])}


def rebuild_dict_space(spec: dict[str, Any]) -> spaces.Dict:
    return observation_space(int(spec["n_candidates"]), float(spec["max_effort"]))
