"""The safety shield: the scripted agents' reflexes applied to any agent's actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import kinexplore.envs  # noqa: F401 - registers the environments
from kinexplore.agents.evaluation.harness import make_agent, play_episode
from kinexplore.agents.shield import ShieldedActions, ShieldedAgent, shield
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.motion import MAX_SECONDARY_RATE
from kinexplore.identification.kinematics import Actuation

SCISSORS = "kinexplore/Scissors-v0"
ARMS = Actuation()
STRAIN_EFFORT = ARMS.strain_effort  # N m


def observation(effort=(0.0, 0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0, 0.0)) -> dict:
    return {"joint_effort": np.array(effort, dtype=np.float32),
            "joint_vel": np.array(velocity, dtype=np.float32)}


def action(pas, move) -> dict:
    return {"pas": np.array(pas, dtype=np.int8), "move": np.array(move, dtype=np.float32)}


def test_a_primary_joint_pushing_into_its_strain_is_released():
    strained = STRAIN_EFFORT + 1.0  # N m
    out = shield(action([1, 1, 0, 0], [0.5, 0.5, 0.0, 0.0]), observation([strained, 1, 0, 0]),
                 ARMS)
    np.testing.assert_array_equal(out["pas"], [0, 1, 0, 0])
    np.testing.assert_allclose(out["move"], [0.5, 0.5, 0.0, 0.0])


def test_a_strained_joint_backing_off_and_an_easy_one_stay_primary():
    strained = STRAIN_EFFORT + 1.0
    proposed = action([1, 1, 0, 0], [-0.5, 0.2, 0.0, 0.0])  # joint 0 moves against its effort
    out = shield(proposed, observation([strained, STRAIN_EFFORT - 1.0, 0, 0]), ARMS)
    np.testing.assert_array_equal(out["pas"], proposed["pas"])
    np.testing.assert_allclose(out["move"], proposed["move"])


def test_a_whipping_secondary_joint_brakes_every_joint():
    out = shield(action([1, 1, 0, 0], [0.5, 0.5, 0.0, 0.0]),
                 observation(velocity=[0, 0, 2 * MAX_SECONDARY_RATE, 0]), ARMS)
    np.testing.assert_array_equal(out["pas"], [1, 1, 1, 1])
    np.testing.assert_allclose(out["move"], 0.0)


class Pusher:
    """Always drives arm 1's joints the same way, with arm 2 compliant."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return action([1, 1, 0, 0], [0.8, 0.8, 0.0, 0.0]), state

    def reset(self) -> None:
        pass

    def found_mobility(self) -> int | None:
        return None


def test_the_shielded_agent_passes_every_action_through_the_shield():
    env = gym.make(SCISSORS)
    obs, _ = env.reset(seed=0)
    robot = env.unwrapped.robot
    agent = ShieldedAgent(Pusher(), robot)
    released = 0
    for _ in range(200):
        out, _ = agent.predict(obs)
        expected = shield(Pusher().predict(obs)[0], obs, robot.actuation)
        np.testing.assert_array_equal(out["pas"], expected["pas"])
        released += int(out["pas"].sum() < 2)
        obs, *_ = env.step(out)
    env.close()
    assert released > 0  # the push reached a strain the shield acted on


def test_the_shielded_agent_keeps_the_wrapped_agents_answer():
    env = gym.make(SCISSORS)
    inner = make_agent(SCRIPTED_AGENTS["mobility-search"], env, 1)
    agent = ShieldedAgent(inner, env.unwrapped.robot)
    episode = play_episode(env, agent, "search-shielded", SCISSORS, seed=0, max_steps=400)
    env.close()
    assert inner.found_mobility() is not None
    assert agent.found_mobility() == inner.found_mobility() == episode.found_mobility


def test_batched_observations_get_batched_actions():
    env = gym.make(SCISSORS)
    obs, _ = env.reset(seed=0)
    batch = {k: np.asarray(v)[None] for k, v in obs.items()}
    out, _ = ShieldedAgent(Pusher(), env.unwrapped.robot).predict(batch)
    assert out["pas"].shape == (1, 4) and out["move"].shape == (1, 4)
    env.close()


class ActionRecorder(gym.Wrapper):
    """Keeps every action the environment below it received."""

    def reset(self, **kwargs):
        self.received = []
        return self.env.reset(**kwargs)

    def step(self, action):
        self.received.append(action)
        return self.env.step(action)


def test_the_training_wrapper_forwards_the_shielded_action():
    recorder = ActionRecorder(gym.make(SCISSORS))
    env = ShieldedActions(recorder)
    obs, _ = env.reset(seed=0)
    expected = []
    for _ in range(150):
        proposed = Pusher().predict(obs)[0]
        expected.append(shield(proposed, obs, ARMS))
        obs, *_ = env.step(proposed)
    env.close()
    for got, want in zip(recorder.received, expected, strict=True):
        np.testing.assert_array_equal(got["pas"], want["pas"])
        np.testing.assert_allclose(got["move"], want["move"])
    assert any(a["pas"].sum() < 2 for a in recorder.received)  # the shield did act


def test_the_strain_effort_follows_the_simulated_torque_limit():
    """A stronger arm strains later: the shield reads the level from the env's robot, so an
    effort that is a strain on the default arms is not one on arms of twice the torque."""
    strong = Actuation(torque_limit=2 * ARMS.torque_limit)
    effort = 0.5 * (ARMS.strain_effort + strong.strain_effort)  # N m: between the two levels
    proposed = action([1, 1, 0, 0], [0.5, 0.5, 0.0, 0.0])
    np.testing.assert_array_equal(shield(proposed, observation([effort, 0, 0, 0]), ARMS)["pas"],
                                  [0, 1, 0, 0])
    np.testing.assert_array_equal(shield(proposed, observation([effort, 0, 0, 0]), strong)["pas"],
                                  proposed["pas"])
