"""The model-predictive information-gain explorer: closure prediction, scoring, risk bound."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import kinexplore.envs  # noqa: F401  (registers the ids)
from kinexplore.agents.evaluation.harness import make_agent, play_episode
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.info_gain import (
    ClosurePredictor,
    InfoGainAgent,
    RiskGovernor,
    worst_ratio_and_logdet,
)
from kinexplore.envs.robot import default_robot
from kinexplore.identification.chain import chain_model
from kinexplore.identification.scoring import tolerances


def _held_scissors(seed: int = 0):
    """A reset scissors env, its public robot, the true constants and the object's joints
    (the truth is read here by the test, never by the agent)."""
    env = gym.make("kinexplore/Scissors-v0")
    obs, _ = env.reset(seed=seed)
    base = env.unwrapped
    return env, obs, base.robot, base.linkage


def test_info_gain_is_a_registered_scripted_agent():
    assert SCRIPTED_AGENTS["info-gain"] is InfoGainAgent


def test_an_exactly_constrained_rollout_keeps_the_chain_closed():
    """With m = p + 1 primary joints the predicted arm and object joints close the chain at
    every step, and the primary joints move by exactly their commanded rates."""
    env, obs, robot, truth = _held_scissors()
    predictor = ClosurePredictor(robot)
    q = np.asarray(obs["joint_pos"], dtype=float)
    z = predictor.pose(q)
    q_obj = predictor.object_joints(truth.structure, truth.x, z, None)
    out = predictor.rollout(truth.structure, truth.x, q, q_obj, (0, 2), np.array([1.0, 1.0]), 5)
    assert out is not None
    arms, objs, factor = out
    model = chain_model(truth.structure)
    for arm, obj in zip(arms, objs, strict=True):
        gap = predictor.pose(arm) - model.predict(truth.x, obj[None])[0]
        gap[2] = (gap[2] + math.pi) % (2 * math.pi) - math.pi
        assert np.max(np.abs(gap)) < 1e-6
    step = robot.actuation.max_speed * robot.actuation.control_period * factor
    assert arms[-1, 0] - q[0] == pytest.approx(5 * step)
    assert arms[-1, 2] - q[2] == pytest.approx(5 * step)
    env.close()


def test_a_learned_stop_rules_out_motion_towards_it_only():
    env, obs, robot, truth = _held_scissors()
    predictor = ClosurePredictor(robot)
    q = np.asarray(obs["joint_pos"], dtype=float)
    q_obj = predictor.object_joints(truth.structure, truth.x, predictor.pose(q), None)
    free = predictor.rollout(truth.structure, truth.x, q, q_obj, (1, 3), np.array([1.0, -1.0]), 4)
    assert free is not None
    direction = float(np.sign(free[1][-1, 0] - q_obj[0]))
    stop = [(0, float(q_obj[0]) + 0.005 * direction, direction)]
    ahead = predictor.rollout(truth.structure, truth.x, q, q_obj, (1, 3), np.array([1.0, -1.0]),
                              4, stop)
    back = predictor.rollout(truth.structure, truth.x, q, q_obj, (1, 3),
                             np.array([-1.0, 1.0]), 4, stop)
    assert ahead is None and predictor.why == "stop"
    assert back is not None
    env.close()


def test_the_worst_ratio_is_the_largest_std_in_tolerance_units():
    tol = tolerances(chain_model("R"))
    std = np.array([0.5e-3, 2e-3, 1e-3, 1e-3])
    info = np.diag(std**-2.0)
    worst, logdet = worst_ratio_and_logdet("R", info)
    assert worst == pytest.approx(np.max(std / tol), rel=1e-6)
    assert logdet == pytest.approx(float(np.sum(np.log((tol / std) ** 2))), rel=1e-6)


def _obs(effort, vel):
    return {"joint_effort": np.asarray(effort, float), "joint_vel": np.asarray(vel, float)}


def test_the_risk_governor_tells_a_stall_from_a_transient_and_backs_off():
    """Efforts rising while the primary joints keep their commanded speed are the chain's
    inertia ('fast': slow down); rising while they stall is the object resisting ('stall'),
    after which the margin is tighter.  A joint already moving against its effort is backing
    off and never trips it."""
    actuation = default_robot().actuation
    speed = actuation.max_speed
    pas = np.array([1, 0, 1, 0])
    move = np.array([1.0, 0.0, 1.0, 0.0])
    risk = RiskGovernor(actuation.strain_effort, speed)
    assert risk.update(_obs([0.5, 0, 0.4, 0], [speed, 0, speed, 0]), pas, move) == ""
    strong = actuation.strain_effort + 1.0
    assert risk.update(_obs([strong, 0, 0.4, 0], [speed, 0, speed, 0]), pas, move) == "fast"
    margin = risk.margin
    assert risk.update(_obs([strong, 0, 0.4, 0], [0.0, 0, 0.0, 0]), pas, move) == "stall"
    assert risk.margin < margin and risk.speed < 1.0
    fresh = RiskGovernor(actuation.strain_effort, speed)
    assert fresh.update(_obs([-strong, 0, 0.1, 0], [speed, 0, speed, 0]), pas, move) == ""


@pytest.mark.parametrize("env_id", ["kinexplore/Scissors-v0", "kinexplore/Glasses-v0"])
def test_info_gain_identifies_the_paper_examples_safely(env_id):
    env = gym.make(env_id)
    agent = make_agent(SCRIPTED_AGENTS["info-gain"], env, 0)
    ep = play_episode(env, agent, "info-gain", env_id, 0)
    env.close()
    assert ep.success and not ep.damaged and not ep.false_identification
    assert ep.steps < 100
