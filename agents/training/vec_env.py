"""stable-baselines3's VecEnv over the native vector env (``kinexplore train --vec-env native``).

:class:`NativeVecEnv` turns :class:`~kinexplore.envs.vector.LinkageVectorEnv` into what
:func:`~kinexplore.agents.training.train_env.make_training_env` gives SB3 for one env, for N at
once: Box(8) actions (:func:`~kinexplore.envs.wrappers.box_to_dict`, through the
:func:`~kinexplore.agents.shield.shield` when asked), the training-only reward terms of the
shaping (:func:`~kinexplore.agents.training.train_env.reward_wrappers`), and the flat observation
scaled to [-1, 1] (:class:`~kinexplore.envs.wrappers.ObservationScaler`).  SB3
resets an env in the step that ends its episode (the final observation goes to
``info["terminal_observation"]``), so the adapter resets it at once instead of leaving it to
the vector env's next-step autoreset; with the same seeds it plays the episodes a
``DummyVecEnv`` of training envs plays.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from ...envs.robot import robot_of
from ...envs.spaces import dict_space
from ...envs.vector import LinkageVectorEnv
from ...envs.wrappers import BOX_SIZE, ObservationScaler, box_to_dict
from ..shield import shield
from .train_config import RewardShaping
from .train_env import RewardTerm, reward_wrappers, with_term


class NativeVecEnv(VecEnv):
    """SB3's VecEnv API over a :class:`LinkageVectorEnv`, with the training env's actions,
    reward terms and observation (see the module docstring).

    ``NativeVecEnv(venv, shaping)`` takes a made :class:`LinkageVectorEnv` (``gym.make_vec(id,
    num_envs=N, vectorization_mode="vector_entry_point")``); :meth:`from_id` makes it from an
    environment id.
    """

    @classmethod
    def from_id(cls, env_id: str, num_envs: int, env_kwargs: dict[str, Any] | None = None, *,
                shaping: RewardShaping | None = None) -> NativeVecEnv:
        """``num_envs`` envs of ``env_id`` made with ``env_kwargs`` as one native vector env,
        behind SB3's API; TypeError if the id has no native vector env."""
        venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                            **(env_kwargs or {}))
        if not isinstance(venv, LinkageVectorEnv):
            venv.close()
            raise TypeError(f"{env_id} with {env_kwargs or {}} has no native vector env "
                            f"(got {type(venv).__name__})")
        return cls(venv, shaping)

    def __init__(self, venv: LinkageVectorEnv, shaping: RewardShaping | None = None) -> None:
        self.venv = venv
        self.shaping = shaping or RewardShaping()
        self.scaler = ObservationScaler(dict_space(venv.single_observation_space))
        super().__init__(venv.num_envs, self.scaler.space,
                         spaces.Box(-1.0, 1.0, (BOX_SIZE,), np.float32))
        # Each env's reward terms, as the training env's wrappers would hold them.
        self.terms: list[list[RewardTerm]] = [
            [wrap(env).term for wrap in reward_wrappers(self.shaping)] for env in venv.envs]
        self._actuations = [robot_of(env).actuation for env in venv.envs]
        self._last: list[dict[str, np.ndarray]] = [{} for _ in venv.envs]
        self._actions = np.zeros((self.num_envs, BOX_SIZE), np.float32)

    def _started(self, i: int, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Env i's episode starts at ``obs``: its terms reset; the scaled observation."""
        self._last[i] = obs
        for term in self.terms[i]:
            term.reset(obs)
        return self.scaler(obs)

    def reset(self) -> np.ndarray:
        flat = [self._started(i, self.venv.reset_env(i, seed=self._seeds[i],
                                                     options=self._options[i] or None)[0])
                for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return np.stack(flat)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        actions = []
        for i, box in enumerate(self._actions):
            action = box_to_dict(box)
            if self.shaping.shield:
                action = shield(action, self._last[i], self._actuations[i])
            actions.append(action)
        flat, rewards, dones, infos = [], [], [], []
        for i, result in enumerate(self.venv.step_envs(actions)):
            for term in self.terms[i]:
                result = with_term(*result, term.name, term(result[0], result[4]))
            obs, reward, terminated, truncated, info = result
            self._last[i] = obs
            scaled = self.scaler(obs)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if done:
                info["terminal_observation"] = scaled
                scaled = self._started(i, self.venv.reset_env(i)[0])
            flat.append(scaled)
            rewards.append(float(reward))
            dones.append(done)
            infos.append(info)
        return (np.stack(flat), np.array(rewards, dtype=np.float32), np.array(dones), infos)

    def close(self) -> None:
        self.venv.close()

    def _envs(self, indices: VecEnvIndices) -> list[gym.Env]:
        return [self.venv.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._envs(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._envs(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any,
                   indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs)
                for env in self._envs(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._envs(indices)]  # the envs are bare LinkageEnvs

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

