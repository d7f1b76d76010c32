"""The public robot carries the arms' actuation, and every scripted agent scales to it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import run_episode
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.mobility import MobilitySearch
from kinexplore.baselines.motion import CartesianTracker
from kinexplore.cli import main
from kinexplore.envs.robot import ArmPhysics, default_robot
from kinexplore.envs.world import WorldConfig
from kinexplore.identification.kinematics import STRAIN_FRACTION, Actuation

SCISSORS = "kinexplore/Scissors-v0"
DEFAULT = ArmPhysics()
FAST = {"physics": ArmPhysics(max_speed=2 * DEFAULT.max_speed),
        "world": WorldConfig(dt=0.008, substeps=5)}
"""Arms twice as fast, simulated in 5 substeps of 8 ms (the same 40 ms control period)."""


def public_robot(env_id: str, env_kwargs: dict | None = None):
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return env.unwrapped.robot
    finally:
        env.close()


def test_the_env_publishes_the_actuation_it_simulates():
    physics = ArmPhysics(max_speed=1.5, torque_limit=14.0)
    world = WorldConfig(dt=0.005, substeps=6)
    env = gym.make(SCISSORS, physics=physics, world=world)
    actuation = env.unwrapped.robot.actuation
    env.close()
    assert actuation.max_speed == 1.5
    assert actuation.torque_limit == 14.0
    assert actuation.control_period == pytest.approx(0.03)
    assert actuation.strain_effort == pytest.approx(STRAIN_FRACTION * 14.0)


def test_the_default_actuation_is_the_default_environments():
    robot = public_robot(SCISSORS)
    assert robot.actuation == Actuation()
    assert Actuation().control_period == WorldConfig().control_period
    assert robot.arms == default_robot().arms


@pytest.mark.parametrize("bad", [{"max_speed": 0.0}, {"control_period": -0.04},
                                 {"torque_limit": float("nan")}, {"max_speed": "fast"}])
def test_actuation_rejects_non_positive_values(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        Actuation(**bad)


def test_the_cartesian_tracker_commands_the_same_joint_speed_on_faster_arms():
    robot = default_robot()
    fast = public_robot(SCISSORS, FAST)
    q = np.array([0.9, 1.1])
    target, velocity = np.array([-0.2, 0.6]), np.array([0.05, -0.02])
    slow_move = CartesianTracker(robot).move(q, target, velocity)
    fast_move = CartesianTracker(fast).move(q, target, velocity)
    np.testing.assert_allclose(fast_move * fast.actuation.max_speed,
                               slow_move * robot.actuation.max_speed)
    np.testing.assert_allclose(fast_move, 0.5 * slow_move)


def probe_travel(actuation: Actuation) -> tuple[int, float]:
    """Steps and joint travel (rad) of the first probe of the mobility search, fed a chain
    that never moves."""
    search = MobilitySearch(actuation)
    still = {"joint_pos": np.zeros(4), "joint_vel": np.zeros(4), "joint_effort": np.zeros(4)}
    moving, travel = 0, 0.0
    action = search.act(still)
    while action is not None and search.records == []:
        if np.any(action["move"] != 0):
            moving += 1
            travel += (float(np.max(np.abs(action["move"])))
                       * actuation.max_speed * actuation.control_period)
        action = search.act(still)
    return moving, travel


def test_the_mobility_probe_covers_the_same_angle_on_faster_arms():
    slow_steps, slow_travel = probe_travel(Actuation())
    fast_steps, fast_travel = probe_travel(Actuation(max_speed=2 * Actuation().max_speed))
    assert fast_steps == slow_steps // 2
    assert fast_travel == pytest.approx(slow_travel)


@pytest.mark.slow
def test_the_paper_pipeline_succeeds_on_faster_arms_with_another_time_step():
    episode = run_episode(SCRIPTED_AGENTS["paper-pipeline"], "paper-pipeline", SCISSORS, 0,
                          env_kwargs=FAST)
    assert episode.success and not episode.false_identification
    assert episode.found_mobility == episode.true_mobility == 2
    assert not episode.damaged and episode.physics_failure == ""


@pytest.mark.slow
def test_the_doubled_speed_and_time_step_go_through_env_kwargs(capsys):
    import json

    kwargs = {"physics": {"max_speed": 2 * DEFAULT.max_speed},
              "world": {"dt": 0.008, "substeps": 5}}
    code = main(["evaluate", "--agent", "paper-pipeline", "--env", SCISSORS, "--episodes", "1",
                 "--json", "--env-kwargs", json.dumps(kwargs)])
    assert code == 0
    (episode,) = json.loads(capsys.readouterr().out)["episodes"]
    assert episode["success"] and episode["found_mobility"] == 2
