"""The native vector environment: N linkage environments whose physics runs batched."""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array, iterate

from .linkage_env import Act, LinkageEnv, Obs
from .registration import MAX_EPISODE_STEPS
from .world_batch import WorldBatch

BATCH_MIN_ENVS = 8
"""Fewest envs whose chains are stepped in one shared Space (:class:`WorldBatch`) by default;
fewer step their own worlds one after the other.  A batched substep has a fixed numpy cost and
saves each chain's Python servo: at 1, 4, 8 and 16 worlds the batch ran 0.46x, 1.00x, 1.23x and
1.48x as fast as World.step on each (benchmarks/results/vector_env.txt).  Both ways give the
same trajectories."""


class LinkageVectorEnv(VectorEnv[Obs, Act, np.ndarray]):
    """
    ## Description

    `num_envs` copies of :class:`~kinexplore.envs.linkage_env.LinkageEnv` (same arguments) in
    one object, made by `gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`
    for every kinexplore id.  From `BATCH_MIN_ENVS` envs the chains are stepped together: all of
    them live in one pymunk `Space` (:class:`~kinexplore.envs.world_batch.WorldBatch`), with one
    batched read of the arm links' angles and rates and one batched write of the servo torques
    per substep, the servo itself in numpy over all N x 4 joints.  Everything else stays per
    environment: each has its own random generator, linkage, disturbances, sensor noise, online
    identifier, observation, reward and episode end, so that env i gives exactly the trajectory
    `gym.make(id)` gives with the same seed and actions (tests/test_vector_env.py).  A chain
    that is damaged at a substep stops at that substep while the others finish the step.

    ## Action Space

    The single env's `Dict({"pas": MultiBinary(4), "move": Box(-1, 1, (4,))})` batched by
    `gymnasium.vector.utils.batch_space`: `{"pas": (N, 4) int8, "move": (N, 4) float32}`.

    ## Observation Space

    The single env's Dict observation batched the same way: every entry gains a leading axis
    of N (`single_observation_space` is the single env's).

    ## Rewards

    Each env's own reward (see `LinkageEnv`), as a float64 array (N,).

    ## Episode End

    Each env's termination and truncation, plus truncation after `max_episode_steps` steps (the
    registration's 500 unless given), as `gym.make`'s `TimeLimit` does.  Gymnasium 1.x's
    next-step autoreset (`metadata["autoreset_mode"]` is `AutoresetMode.NEXT_STEP`): the step
    after an env's episode ends resets that env instead, ignores its action and returns its
    first observation with reward 0, `terminated` and `truncated` False and the reset's info.
    `reset(options={"reset_mask": mask})` resets only the envs of a boolean mask (N,).

    ## Information

    The single envs' info dicts batched as Gymnasium's vector envs do: each key holds an array
    (N,) (an object array for strings and dicts) and `"_key"` a boolean mask of the envs that
    gave it.

    ## Arguments

    - `num_envs`: N.
    - `max_episode_steps`: step budget of an episode (None: none).
    - `batch_physics`: step the chains in one shared Space (True) or each in its own (False);
      None (default) batches from `BATCH_MIN_ENVS` envs.  The trajectories are the same.
    - every other keyword is `LinkageEnv`'s (`linkage`, `noise`, `damage_force`, ...);
      `render_mode` may be None or `"rgb_array"` (`render()` returns one frame per env).

    ## Version History

    - v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": LinkageEnv.metadata["render_fps"],
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, *,
                 max_episode_steps: int | None = MAX_EPISODE_STEPS,
                 batch_physics: bool | None = None,
                 render_mode: str | None = None, **env_kwargs: Any) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.envs = [LinkageEnv(render_mode=render_mode, **env_kwargs)
                     for _ in range(self.num_envs)]
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        if batch_physics is None:
            batch_physics = self.num_envs >= BATCH_MIN_ENVS
        self._batch = WorldBatch() if batch_physics else None
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._obs: list[Obs | None] = [None] * self.num_envs

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        """Reset every env (or those of ``options["reset_mask"]``).  ``seed``: None, an int
        (env i gets ``seed + i``) or one seed (or None) per env."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            super().reset(seed=seed)
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"expected {self.num_envs} seeds, got {len(seeds)}")
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must be a bool array ({self.num_envs},)")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            infos = self._add_info(infos, self.reset_env(i, seed=seeds[i], options=options)[1],
                                   i)
        return self._batched_obs(), infos

    def reset_env(self, i: int, *, seed: int | None = None,
                  options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        """Reset env ``i`` alone (it will not autoreset at the next step); its observation and
        info."""
        obs, info = self.envs[i].reset(seed=seed, options=options)
        self._obs[i] = obs
        self._elapsed[i] = 0
        self._autoreset[i] = False
        return obs, info

    def step(self, actions: Act) -> tuple[Obs, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        results = self.step_envs(list(iterate(self.action_space, actions)))
        infos: dict[str, Any] = {}
        for i, result in enumerate(results):
            infos = self._add_info(infos, result[4], i)
        return (self._batched_obs(), np.array([r[1] for r in results], dtype=np.float64),
                np.array([r[2] for r in results], dtype=bool),
                np.array([r[3] for r in results], dtype=bool), infos)

    def step_envs(self, actions: list[Act]) -> list[tuple[Obs, float, bool, bool,
                                                           dict[str, Any]]]:
        """:meth:`step` unbatched: one Dict action per env in, each env's (observation, reward,
        terminated, truncated, info) out, with the same next-step autoreset."""
        if any(o is None for o in self._obs) or len(actions) != self.num_envs:
            raise RuntimeError("call reset() before step(), with one action per env")
        results: list[tuple[Obs, float, bool, bool, dict[str, Any]]] = []
        stepping: list[int] = []
        commands = []
        for i, action in enumerate(actions):
            env = self.envs[i]
            if self._autoreset[i]:
                obs, info = self.reset_env(i)
                results.append((obs, 0.0, False, False, info))
            else:
                results.append(({}, 0.0, False, False, {}))  # filled in below
                commands.append(env.command(action))
                stepping.append(i)
        if stepping:
            worlds = [self.envs[i]._sim() for i in stepping]
            if self._batch is None:
                efforts = [w.step(*c) for w, c in zip(worlds, commands, strict=True)]
            else:
                efforts = list(self._batch.step(worlds, np.array([c[0] for c in commands]),
                                                np.array([c[1] for c in commands]),
                                                np.array([c[2] for c in commands])))
            for i, effort in zip(stepping, efforts, strict=True):
                env = self.envs[i]
                obs, reward, terminated, truncated, info = env.conclude_step(
                    effort, env.physics_failure())
                self._obs[i] = obs
                self._elapsed[i] += 1
                if self.max_episode_steps is not None and (
                        self._elapsed[i] >= self.max_episode_steps):
                    truncated = True
                self._autoreset[i] = terminated or truncated
                results[i] = (obs, reward, terminated, truncated, info)
        return results

    def _batched_obs(self) -> Obs:
        out = cast(Obs, create_empty_array(self.single_observation_space, self.num_envs))
        return cast(Obs, concatenate(self.single_observation_space, self._obs, out))

    def render(self) -> tuple[Any, ...] | None:
        """One frame per env (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()

