"""Box spaces for the tools that take nothing else: the Box(8) action (stable-baselines3 has no
Dict actions), the flat observation scaled to [-1, 1], and both at once (:func:`flat_spaces`,
what ``gym.make(id, flat=True)`` and the ``...Flat-v0`` ids build, see :mod:`.flat`).

The environment SB3 trains and evaluates on is
:func:`kinexplore.agents.training.train_env.make_training_env`: these wrappers, with the
training-only reward terms between the action and the observation."""

from __future__ import annotations

from typing import cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike

from ..constants import N_JOINTS
from .spaces import dict_space

BOX_SIZE = 2 * N_JOINTS
"""Values of the Box action: a PAS flag, then a move, for every joint."""

BOX_ACTION = spaces.Box(-1.0, 1.0, (BOX_SIZE,), np.float32)
"""The Box action space: ``Box(-1, 1, (8,))`` (to compare with; an environment or a model
takes its own, :func:`box_action_space`)."""


def box_action_space() -> spaces.Box:
    """A Box action space of its own: seeding or sampling it (as SB3's ``set_random_seed``
    and ``action_space.sample()`` do) leaves every other one, and :data:`BOX_ACTION`, as it
    was."""
    return spaces.Box(-1.0, 1.0, (BOX_SIZE,), np.float32)


class BoxActionWrapper(gym.ActionWrapper):
    """Action ``Box(-1, 1, (8,))``: the first four values > 0 select PAS joints, the last four
    are the moves."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = box_action_space()

    def action(self, action: ArrayLike) -> dict[str, np.ndarray]:
        return box_to_dict(action)


def box_to_dict(action: ArrayLike) -> dict[str, np.ndarray]:
    """The environments' Dict action from a Box(8) one: values > 0 in the first four select
    PAS joints, the last four are the moves."""
    a = np.asarray(action, dtype=float).reshape(-1)
    if a.size != BOX_SIZE:
        raise ValueError(f"expected {BOX_SIZE} action values, got {a.size}")
    return {"pas": (a[:N_JOINTS] > 0).astype(np.int8), "move": a[N_JOINTS:].astype(np.float32)}


def boxes_to_dict(actions: ArrayLike) -> dict[str, np.ndarray]:
    """:func:`box_to_dict` for a batch: (N, 8) Box actions -> the vector env's batched Dict
    action, ``{"pas": (N, 4) int8, "move": (N, 4) float32}``."""
    a = np.asarray(actions, dtype=float)
    if a.ndim != 2 or a.shape[1] != BOX_SIZE:
        raise ValueError(f"expected actions of shape (N, {BOX_SIZE}), got {a.shape}")
    return {"pas": (a[:, :N_JOINTS] > 0).astype(np.int8),
            "move": a[:, N_JOINTS:].astype(np.float32)}


class ObservationScaler:
    """Dict observation -> flat float32 vector in [-1, 1]: flattened as ``FlattenObservation``
    does, then scaled affinely from the space's declared bounds (stateless, so a saved model
    needs no running statistics)."""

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
        """A flat observation (D,), or a batch of them (N, D), scaled."""
        scaled = 2.0 * (np.asarray(flat, dtype=np.float64) - self.low) / self.span - 1.0
        return np.clip(scaled, -1.0, 1.0).astype(np.float32)

    def __call__(self, obs: dict) -> np.ndarray:
        # a Dict of Boxes flattens to one array
        return self.scale_flat(cast(np.ndarray, spaces.flatten(self.dict_space, obs)))

    def batch(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """A vector env's batched Dict observation (each entry (N, ...)) -> (N, D) scaled, in
        the order :meth:`__call__` flattens one."""
        n = len(next(iter(obs.values())))
        flat = np.concatenate([np.asarray(obs[k], dtype=np.float64).reshape(n, -1)
                               for k in self.dict_space.spaces], axis=1)
        return self.scale_flat(flat)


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


def flat_observation(env: gym.Env) -> gym.Env:
    """``env``'s Dict observation flattened and scaled to [-1, 1] (:class:`ObservationScaler`)."""
    return ScaledObservation(gym.wrappers.FlattenObservation(env))


def flat_spaces(env: gym.Env) -> gym.Env:
    """``env`` with the Box(8) action (:class:`BoxActionWrapper`) and the flat observation in
    [-1, 1] (:func:`flat_observation`): the training environment without reward terms."""
    return flat_observation(BoxActionWrapper(env))
