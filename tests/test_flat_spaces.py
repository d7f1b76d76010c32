"""The flat variants: a Box action and a Box observation, by ``gym.make`` argument and by
registered id, which Gymnasium's generic wrappers and CleanRL's continuous PPO take as they
are, for one env and vectorized."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401 - registers the environments
from kinexplore.envs.linkage_env import LinkageEnv
from kinexplore.envs.registration import ENV_IDS, FLAT_ENV_IDS, flat_id
from kinexplore.envs.wrappers import ObservationScaler, box_to_dict

GAMMA = 0.99
STEPS = 6
"""Steps each check plays: enough to cross an episode end at SHORT's budget."""
SHORT = 3
"""Episode budget (steps) where a check needs episodes to end and restart."""


def cleanrl_env(env_id: str, **kwargs) -> gym.Env:
    """The env as CleanRL's Gymnasium 1.x ppo_continuous_action.py builds it (make_env)."""
    env = gym.make(env_id, **kwargs)
    env = gym.wrappers.FlattenObservation(env)
    env = gym.wrappers.RecordEpisodeStatistics(env)
    env = gym.wrappers.ClipAction(env)
    env = gym.wrappers.NormalizeObservation(env)
    env = gym.wrappers.TransformObservation(
        env, lambda obs: np.clip(obs, -10, 10),
        observation_space=gym.spaces.Box(low=-1, high=10, shape=env.observation_space.shape))
    env = gym.wrappers.NormalizeReward(env, gamma=GAMMA)
    return gym.wrappers.TransformReward(env, lambda reward: np.clip(reward, -10, 10))


def play(env, steps: int = STEPS) -> list:
    """Reset, then ``steps`` random actions; the observations."""
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    seen = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        seen.append(obs)
    return seen


def test_every_id_has_its_flat_variant_with_box_spaces():
    assert FLAT_ENV_IDS == tuple(flat_id(i) for i in ENV_IDS)
    assert flat_id("kinexplore/Linkage-v0") == "kinexplore/LinkageFlat-v0"
    registered = {i for i in gym.registry if i.startswith("kinexplore/")}
    assert {flat_id(i) for i in registered if "Flat" not in i} <= registered
    for env_id in FLAT_ENV_IDS:
        env = gym.make(env_id)
        assert env.action_space == gym.spaces.Box(-1.0, 1.0, (8,), np.float32)
        assert isinstance(env.observation_space, gym.spaces.Box)
        assert env.observation_space.shape == (37,)
        assert isinstance(env.unwrapped, LinkageEnv)  # the robot model and identifier are there
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)


def test_the_flat_argument_gives_the_scaled_observation_of_the_dict_env():
    dict_env = gym.make("kinexplore/Glasses-v0")
    flat = gym.make("kinexplore/Glasses-v0", flat=True)
    by_id = gym.make("kinexplore/GlassesFlat-v0")
    scaler = ObservationScaler(dict_env.observation_space)
    obs, _ = dict_env.reset(seed=4)
    np.testing.assert_array_equal(flat.reset(seed=4)[0], scaler(obs))
    np.testing.assert_array_equal(by_id.reset(seed=4)[0], scaler(obs))
    for box in np.random.default_rng(0).uniform(-1, 1, (5, 8)).astype(np.float32):
        obs, reward, *_ = dict_env.step(box_to_dict(box))
        flat_obs, flat_reward, *_ = flat.step(box)
        np.testing.assert_array_equal(flat_obs, scaler(obs))
        assert flat_reward == reward


@pytest.mark.parametrize("env_id", FLAT_ENV_IDS)
def test_cleanrl_wraps_a_flat_id_and_steps(env_id):
    seen = play(cleanrl_env(env_id))
    assert all(o.shape == (37,) for o in seen)


def test_cleanrl_vector_env_steps_across_episode_ends():
    """CleanRL's SyncVectorEnv of make_env thunks, autoresetting in the same step."""
    envs = gym.vector.SyncVectorEnv(
        [lambda: cleanrl_env("kinexplore/LinkageFlat-v0", max_episode_steps=SHORT)] * 2,
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    assert isinstance(envs.single_action_space, gym.spaces.Box)
    envs.reset(seed=1)
    ended = 0
    for _ in range(STEPS):
        obs, reward, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 37) and reward.shape == (2,)
        if "final_info" in infos:
            ended += int(np.sum(infos["final_info"]["_episode"]))
    assert ended == 2 * (STEPS // SHORT)


@pytest.mark.parametrize("mode", ["vector_entry_point", "sync"])
def test_gymnasium_vector_wrappers_take_make_vec_of_a_flat_id(mode):
    """The vector versions of CleanRL's wrappers over ``gym.make_vec`` (the native vector env,
    batched physics, and a SyncVectorEnv)."""
    vec = gym.wrappers.vector
    envs = gym.make_vec("kinexplore/ScissorsFlat-v0", num_envs=2, vectorization_mode=mode,
                        max_episode_steps=SHORT)
    envs = vec.RecordEpisodeStatistics(envs)
    envs = vec.ClipAction(envs)
    envs = vec.NormalizeObservation(envs)
    envs = vec.TransformObservation(envs, lambda obs: np.clip(obs, -10, 10))
    envs = vec.NormalizeReward(envs, gamma=GAMMA)
    envs = vec.TransformReward(envs, lambda reward: np.clip(reward, -10, 10))
    seen = play(envs)
    assert all(o.shape == (2, 37) for o in seen)


def test_the_native_flat_vector_env_plays_the_single_envs_episodes():
    single = gym.make("kinexplore/ScissorsFlat-v0")
    envs = gym.make_vec("kinexplore/Scissors-v0", num_envs=2, flat=True)
    assert envs.single_observation_space == single.observation_space
    obs, _ = envs.reset(seed=[7, 8])
    np.testing.assert_array_equal(obs[0], single.reset(seed=7)[0])
    for box in np.random.default_rng(1).uniform(-1, 1, (4, 2, 8)).astype(np.float32):
        obs, reward, *_ = envs.step(box)
        one, one_reward, *_ = single.step(box[0])
        np.testing.assert_array_equal(obs[0], one)
        assert reward[0] == one_reward


@pytest.mark.parametrize("wrap", [
    gym.wrappers.ClipAction,
    lambda env: gym.wrappers.RescaleAction(env, np.float32(-2.0), np.float32(2.0)),
    gym.wrappers.NormalizeObservation,
])
def test_gymnasiums_action_and_observation_wrappers_take_the_flat_env(wrap):
    play(wrap(gym.make("kinexplore/LinkageFlat-v0")), steps=2)


@pytest.mark.parametrize("wrap", [
    gym.wrappers.vector.ClipAction,
    lambda env: gym.wrappers.vector.RescaleAction(env, np.float32(-2.0), np.float32(2.0)),
    gym.wrappers.vector.NormalizeObservation,
])
def test_their_vector_versions_take_the_flat_vector_env(wrap):
    play(wrap(gym.make_vec("kinexplore/LinkageFlat-v0", num_envs=2)), steps=2)
