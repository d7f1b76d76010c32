"""Gymnasium API conformance of the linkage environments."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import kinexplore.envs  # noqa: F401  (registers the ids)
from kinexplore.envs import ENV_IDS
from kinexplore.envs.registration import TIER_IDS


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS + TIER_IDS)
def test_gymnasium_check_env_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env_without_warnings(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    from kinexplore.agents.training.train_env import make_training_env

    env = make_training_env(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(env, warn=True)


def _rollout(env_id, seed, steps=60, **kwargs):
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        out.append((obs, reward, info["reward_terms"]))
        if term or trunc:
            obs, _ = env.reset()
    return out


def _same(a, b) -> bool:
    return pickle.dumps(a) == pickle.dumps(b)


@pytest.mark.parametrize("env_id", ENV_IDS + TIER_IDS)
def test_seeded_rollouts_identical(env_id):
    assert _same(_rollout(env_id, 3), _rollout(env_id, 3))
    assert not _same(_rollout(env_id, 3), _rollout(env_id, 4))


def test_pickle_round_trip():
    env = gym.make("kinexplore/Glasses-v0")
    env.reset(seed=1)
    for _ in range(30):
        env.step({"pas": np.array([1, 1, 1, 0]), "move": np.full(4, 0.3, np.float32)})
    blob = pickle.dumps(env.unwrapped)
    a, b = pickle.loads(blob), pickle.loads(blob)
    action = {"pas": np.array([1, 1, 1, 0]), "move": np.array([0.5, -0.2, 0.1, 0], np.float32)}
    for _ in range(20):
        oa, ra, *_ = a.step(action)
        ob, rb, *_ = b.step(action)
        assert _same(oa, ob) and ra == rb
    # a restore is close to, though not bit-identical with, the original (pymunk restores)
    for _ in range(20):
        oo, *_ = env.unwrapped.step(action)
    assert np.allclose(oo["joint_pos"], oa["joint_pos"], atol=0.05)


def test_sync_and_async_vector_envs_agree():
    fns = [lambda: gym.make("kinexplore/Linkage-v0") for _ in range(2)]
    sync = gym.vector.SyncVectorEnv(fns)
    asyn = gym.vector.AsyncVectorEnv(fns)
    try:
        os_, _ = sync.reset(seed=7)
        oa, _ = asyn.reset(seed=7)
        assert all(np.array_equal(os_[k], oa[k]) for k in os_)
        sync.action_space.seed(0)
        for _ in range(15):
            act = sync.action_space.sample()
            rs = sync.step(act)
            ra = asyn.step(act)
            assert all(np.array_equal(rs[0][k], ra[0][k]) for k in rs[0])
            assert np.array_equal(rs[1], ra[1])
    finally:
        sync.close()
        asyn.close()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_refused(bad):
    env = gym.make("kinexplore/Scissors-v0")
    env.reset(seed=0)
    move = np.zeros(4, np.float32)
    move[2] = bad
    with pytest.raises(ValueError):
        env.unwrapped.step({"pas": np.ones(4, np.int8), "move": move})


def test_out_of_range_moves_are_clipped():
    runs = []
    for scale in (1.0, 50.0):
        env = gym.make("kinexplore/Scissors-v0")
        env.reset(seed=0)
        move = np.array([1.0, -1.0, 0.0, 0.0], np.float32) * scale
        obs, *_ = env.unwrapped.step({"pas": np.array([1, 1, 0, 0]), "move": move})
        runs.append(obs["joint_pos"])
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_long_random_run_stays_in_space(env_id):
    env = gym.make(env_id)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    for _ in range(1500):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert np.isfinite(reward)
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        if term or trunc:
            obs, _ = env.reset()


PUBLIC_OBSERVATION = {"joint_pos", "joint_vel", "joint_effort", "pas", "estimate", "std",
                      "residual", "structure_probs"}
"""What a real robot would have: its own joints' sensors, the commanded partition, and the
identifier's outputs computed from those sensors."""


def test_truth_is_hidden_and_robot_public():
    """The observation holds the robot's sensors and the identifier's outputs only: at reset,
    objects of different structures and constants give the same belief part (nothing from the
    hidden linkage), and only the noisy joint readings differ."""
    env = gym.make("kinexplore/Linkage-v0")
    beliefs, structures = [], set()
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        assert set(obs) == PUBLIC_OBSERVATION
        structures.add(env.unwrapped.linkage.structure)
        beliefs.append({k: obs[k] for k in PUBLIC_OBSERVATION if not k.startswith("joint_")})
    assert len(structures) > 1  # the four objects differ
    for belief in beliefs[1:]:
        for key, value in belief.items():
            np.testing.assert_array_equal(value, beliefs[0][key], err_msg=key)
    u = gym.make("kinexplore/Scissors-v0").unwrapped
    u.reset(seed=0)
    assert u.robot.bases.shape == (2, 3) and u.robot.link_lengths.shape == (2, 2)
    assert u.linkage.structure == "R"  # the truth is there, for the harness to score


def test_rgb_render():
    pytest.importorskip("pygame")
    env = gym.make("kinexplore/Glasses-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(25):
        env.step({"pas": np.array([1, 1, 1, 0]), "move": np.full(4, 0.4, np.float32)})
    img = env.render()
    assert img.shape == (576, 768, 3) and img.dtype == np.uint8
    env.close()
