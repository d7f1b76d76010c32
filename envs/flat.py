"""The registered entry points: an environment with its own Dict spaces, or with flat Box ones.

``gym.make(id, flat=True)`` (and every ``kinexplore/...Flat-v0`` id, which sets it) gives the
Box(8) action and the flat observation scaled to [-1, 1] (:func:`~.wrappers.flat_spaces`), the
spaces that generic RL code and Gymnasium's ``ClipAction``, ``RescaleAction`` and
``NormalizeObservation`` take; ``gym.make_vec(id, num_envs=N, flat=True)`` gives the same
spaces over the native vector env.  ``env.unwrapped`` is the :class:`LinkageEnv` either way,
with its public robot model and its identifier.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv
from gymnasium.wrappers.vector import TransformAction, TransformObservation

from .linkage_env import LinkageEnv
from .spaces import dict_space
from .vector import LinkageVectorEnv
from .wrappers import ObservationScaler, box_action_space, boxes_to_dict, flat_spaces


def make_env(*, flat: bool = False, **kwargs: Any) -> gym.Env:
    """``LinkageEnv(**kwargs)``; with ``flat``, in :func:`~.wrappers.flat_spaces`."""
    env = LinkageEnv(**kwargs)
    return flat_spaces(env) if flat else env


make_env.metadata = LinkageEnv.metadata  # type: ignore[attr-defined]  # gym.make reads the render modes here


def make_vector_env(num_envs: int = 1, *, flat: bool = False, **kwargs: Any) -> VectorEnv:
    """``LinkageVectorEnv(num_envs, **kwargs)``; with ``flat``, its actions (N, 8) and its
    observations (N, D) in [-1, 1], env by env as :func:`make_env` gives them."""
    venv = LinkageVectorEnv(num_envs, **kwargs)
    return flat_vector_spaces(venv) if flat else venv


def flat_vector_spaces(venv: VectorEnv) -> VectorEnv:
    """A vector env of Dict spaces with the single envs' flat spaces, batched."""
    scaler = ObservationScaler(dict_space(venv.single_observation_space))
    actions = TransformAction(venv, boxes_to_dict, single_action_space=box_action_space())
    return TransformObservation(actions, scaler.batch, single_observation_space=scaler.space)
