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


@pytest.mark.parametrize("env_id", ["kinexplore/Linkage-v0", "kinexplore/LinkageFragile-v0",
                                    "kinexplore/LinkageHard-v1"])
def test_no_drawn_object_starts_nearer_a_stop_than_the_prior_allows(env_id):
    """The prior's stop clearance is a true bound: every drawn object's joints start at least
    that far from both their stops (the truth is read by the test, never by an agent)."""
    env = gym.make(env_id)
    revolute, slide = env.unwrapped.prior.stop_clearance()
    nearest = {True: math.inf, False: math.inf}
    for seed in range(40):
        env.reset(seed=seed)
        base = env.unwrapped
        start = base._sim().object_joints()
        angle = chain_model(base.linkage.structure).angle_joints
        for q, (low, high), kind in zip(start, base.linkage.joint_limits, angle, strict=True):
            nearest[bool(kind)] = min(nearest[bool(kind)], q - low, high - q)
    env.close()
    assert nearest[True] >= revolute and nearest[False] >= slide
    # and it is not loose by much: the nearest start seen is within a few times the bound
    assert nearest[True] < 4 * revolute and nearest[False] < 4 * slide


def test_the_prior_has_stops_nearer_on_the_tiers_than_on_linkage():
    from kinexplore.envs.linkage import REVOLUTE_RANGE
    from kinexplore.envs.start import START_JITTER

    plain = gym.make("kinexplore/Linkage-v0").unwrapped.prior.stop_clearance()
    hard = gym.make("kinexplore/LinkageHard-v1").unwrapped.prior.stop_clearance()
    assert plain[0] == pytest.approx((1 - START_JITTER) * REVOLUTE_RANGE)
    assert hard[0] < plain[0] and hard[1] < plain[1]


def test_beyond_the_known_range_an_object_joint_only_creeps():
    """Every step of a rollout that carries an object joint past the range known to be free
    of stops moves it no faster than the creep, however fast the rest of the chain goes."""
    from kinexplore.baselines.info_gain.prediction import MIN_CREEP, SLOWING_TOLERANCE

    env, obs, robot, truth = _held_scissors()
    predictor = ClosurePredictor(robot)
    q = np.asarray(obs["joint_pos"], dtype=float)
    q_obj = predictor.object_joints(truth.structure, truth.x, predictor.pose(q), None)
    free = predictor.rollout(truth.structure, truth.x, q, q_obj, (1, 3), np.array([1.0, -1.0]),
                             6)
    assert free is not None and free[2] == 1.0
    known = (q_obj - 1e-3, q_obj + 1e-3)
    creep = 0.1  # rad/s
    slow = predictor.rollout(truth.structure, truth.x, q, q_obj, (1, 3), np.array([1.0, -1.0]),
                             6, known=known, creep=creep)
    assert slow is not None and MIN_CREEP <= slow[2] < free[2]
    steps = np.abs(np.diff(np.vstack([q_obj, slow[1]]), axis=0))
    assert float(steps.max()) <= creep * robot.actuation.control_period * (1 + SLOWING_TOLERANCE)
    too_slow = predictor.rollout(truth.structure, truth.x, q, q_obj, (1, 3),
                                 np.array([1.0, -1.0]), 6, known=known, creep=1e-4)
    assert too_slow is None and predictor.why == "rate"
    env.close()


def test_presses_are_due_only_where_joints_may_stick_and_the_constants_are_known():
    from kinexplore.baselines.base import ObservedBelief
    from kinexplore.baselines.info_gain.hidden import PRESS_INTERVAL, HiddenModel
    from kinexplore.identification.scoring import STD_FRACTION

    names = chain_model("R").param_names
    tol = tolerances(chain_model("R"))
    known = {n: 0.5 * STD_FRACTION * t for n, t in zip(names, tol, strict=True)}
    vague = {n: 2.0 * t for n, t in zip(names, tol, strict=True)}
    params = dict.fromkeys(names, 0.1)
    friction = gym.make("kinexplore/LinkageFriction-v1").unwrapped.prior
    plain = gym.make("kinexplore/Linkage-v0").unwrapped.prior
    unsure = ObservedBelief("R", 0.6, params, known)
    assert not HiddenModel(plain, 6.0).press_due(unsure, True)
    model = HiddenModel(friction, 6.0)
    assert not model.press_due(ObservedBelief("R", 0.6, params, vague), True)
    assert not model.press_due(ObservedBelief("R", 0.999, params, known), True)
    assert not model.press_due(unsure, False)
    assert model.press_due(unsure, True)
    assert not any(model.press_due(unsure, True) for _ in range(PRESS_INTERVAL - 1))
    assert model.press_due(unsure, True)


def test_a_rollout_is_slowed_for_its_fastest_step_not_its_first():
    """The speed factor keeps every predicted step's secondary joint rate under the brake's
    (the closure's speed-up along the whole horizon)."""
    from kinexplore.baselines.info_gain.prediction import (
        SECONDARY_RATE_FRACTION,
        SLOWING_TOLERANCE,
    )
    from kinexplore.baselines.motion import MAX_SECONDARY_RATE

    env, obs, robot, truth = _held_scissors()
    predictor = ClosurePredictor(robot)
    q = np.asarray(obs["joint_pos"], dtype=float)
    q_obj = predictor.object_joints(truth.structure, truth.x, predictor.pose(q), None)
    top = SECONDARY_RATE_FRACTION * MAX_SECONDARY_RATE * robot.actuation.control_period
    checked = 0
    for pas in ((0, 1), (0, 2), (1, 3), (2, 3)):
        for signs in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)):
            out = predictor.rollout(truth.structure, truth.x, q, q_obj, pas, np.array(signs), 6)
            if out is None:
                continue
            sas = [j for j in range(4) if j not in pas]
            steps = np.abs(np.diff(np.vstack([q, out[0]]), axis=0))[:, sas]
            assert float(steps.max()) <= top * (1 + SLOWING_TOLERANCE)
            checked += 1
    assert checked >= 4
    env.close()


def test_presses_turn_back_sooner_where_the_weakest_object_could_break():
    from kinexplore.baselines.info_gain.hidden import PRESS_TORQUE_GAIN, HiddenModel

    strain = default_robot().actuation.strain_effort
    hard = gym.make("kinexplore/LinkageHard-v1").unwrapped.prior
    friction = gym.make("kinexplore/LinkageFriction-v1").unwrapped.prior
    assert HiddenModel(friction, strain).press_effort == strain
    weak = HiddenModel(hard, strain).press_effort
    assert weak == pytest.approx(hard.damage_range[1][0] / PRESS_TORQUE_GAIN) and weak < strain


def test_presses_run_where_nothing_has_moved_and_every_structure_is_alike():
    from kinexplore.baselines.info_gain.hidden import HiddenModel

    friction = gym.make("kinexplore/LinkageFriction-v1").unwrapped.prior
    assert not HiddenModel(friction, 6.0).press_due(None, True, still=False)
    assert HiddenModel(friction, 6.0).press_due(None, True, still=True)


def test_the_known_range_stops_short_of_the_farthest_a_joint_was_seen():
    from kinexplore.baselines.info_gain.hidden import VISITED_MARGIN, HiddenModel

    model = HiddenModel(gym.make("kinexplore/LinkageHard-v1").unwrapped.prior, 6.0)
    revolute, slide = model.clearance
    start = np.array([0.0, 0.1])
    low, high = model.known("RP", start, None)
    assert np.allclose(high - start, [revolute, slide]) and np.allclose(start - low, high - start)
    seen = (start - 0.5 * np.array([revolute, slide]), start + 3.0 * np.array([revolute, slide]))
    low2, high2 = model.known("RP", start, seen)
    assert np.allclose(low2, low)  # the zone reaches further than what was seen below
    assert np.allclose(high2, seen[1] - VISITED_MARGIN * np.array([revolute, slide]))


def test_info_gain_presses_a_rigid_object_that_never_moved_and_identifies_it():
    """On the hard tier a rigid object gives every structure the same probability until loads
    rule stuck joints out (a development seed); info-gain comes to rest, presses, and is
    right, without breaking the object."""
    env = gym.make("kinexplore/LinkageHard-v1")
    agent = make_agent(SCRIPTED_AGENTS["info-gain"], env, 30086)
    ep = play_episode(env, agent, "info-gain", "kinexplore/LinkageHard-v1", 30086)
    env.close()
    assert ep.true_structure == "" and agent.presses.patterns > 0
    assert ep.success and not ep.damaged
