"""An agent's randomness is independent of the linkage the environment draws."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.stats import chi2_contingency

from kinexplore.baselines.contract import AGENT_STREAM, agent_seed, agent_stream
from kinexplore.baselines.random_agent import RandomAgent

SEEDS = range(200)
INDEPENDENCE_P = 1e-3
"""Smallest p-value of the chi-square test of independence that passes.  With the agent drawing
from the environment's own stream its first partition never exceeded the chain's mobility (0
of 300 seeds, p = 1e-53); independent draws exceed it about 2/9 of the time."""


def test_the_agent_stream_is_not_the_environment_stream():
    for seed in SEEDS:
        env_rng, _ = gym.utils.seeding.np_random(seed)
        agent_rng = np.random.default_rng(agent_stream(seed))
        assert not np.array_equal(env_rng.integers(0, 2**32, 8), agent_rng.integers(0, 2**32, 8))
    child = agent_stream(7)
    assert child.entropy == 7 and child.spawn_key == (AGENT_STREAM,)
    assert agent_seed(7) == agent_seed(7) != 7  # the same episode, a different stream
    with pytest.raises(ValueError, match="non-negative"):
        agent_seed(-1)


def test_a_scripted_agent_given_the_episode_seed_still_draws_its_own_stream():
    env = gym.make("kinexplore/Linkage-v0")
    robot = env.unwrapped.robot
    env.reset(seed=3)
    first = RandomAgent(robot, seed=3).rng.random(4)
    assert not np.array_equal(first, gym.utils.seeding.np_random(3)[0].random(4))
    np.testing.assert_array_equal(first, RandomAgent(robot, seed=3).rng.random(4))


@pytest.mark.slow
def test_what_random_draws_carries_no_information_about_the_linkage():
    """Random exploration's first partition size against the true mobility over 200 episode
    seeds, each agent built with the episode's own seed (the worst case): independent."""
    env = gym.make("kinexplore/Linkage-v0")
    base = env.unwrapped
    table = np.zeros((3, 3))
    for seed in SEEDS:
        obs, _ = env.reset(seed=seed)
        mobility = len(base.linkage.structure) + 1
        action, _ = RandomAgent(base.robot, seed=seed).predict(obs, episode_start=True)
        table[mobility - 1, int(np.sum(action["pas"])) - 1] += 1
    exceeds = sum(table[m, k] for m in range(3) for k in range(3) if k > m)
    assert exceeds >= 0.1 * len(SEEDS)
    assert chi2_contingency(table).pvalue > INDEPENDENCE_P
