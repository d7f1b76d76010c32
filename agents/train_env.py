"""The training environment: the package's SB3 wrappers, scaled observations and an optional
log-error reward term."""

from __future__ import annotations

import math

import gymnasium as gym

from ..envs.belief import ERROR_CAP
from ..envs.wrappers import make_sb3_env
from .observation import ScaledObservation

ERROR_FLOOR = 1e-6
"""Estimate errors (m) below this count as this in the log-error term."""


class LogErrorReward(gym.Wrapper):
    """Adds ``weight * (log e_before - log e_after)`` to the reward, e being the back end's
    estimate error (``info["estimate_error"]``, m, floored at ``ERROR_FLOOR``).

    The environment's own accuracy term is linear in the error, so once the structure is right
    it barely distinguishes 50 um from 5 um; this term telescopes to
    ``weight * log(ERROR_CAP / e_final)`` and rewards every halving of the error alike.  The
    term is in ``info["reward_terms"]["log_error"]``.
    """

    def __init__(self, env: gym.Env, weight: float) -> None:
        super().__init__(env)
        self.weight = float(weight)
        self._log_error = math.log(ERROR_CAP)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._log_error = math.log(max(ERROR_FLOOR, info.get("estimate_error", ERROR_CAP)))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        now = math.log(max(ERROR_FLOOR, info.get("estimate_error", ERROR_CAP)))
        extra = self.weight * (self._log_error - now)
        self._log_error = now
        info = dict(info)
        info["reward_terms"] = {**info.get("reward_terms", {}), "log_error": extra}
        return obs, reward + extra, terminated, truncated, info


def make_training_env(env_id: str, env_kwargs: dict | None = None,
                      log_error_weight: float = 0.0) -> gym.Env:
    """Box(8) actions, flat observations scaled to [-1, 1], optional log-error reward."""
    env = make_sb3_env(env_id, flatten=False, **(env_kwargs or {}))
    if log_error_weight:
        env = LogErrorReward(env, log_error_weight)
    return ScaledObservation(gym.wrappers.FlattenObservation(env))
