"""Physics of the world: closure accuracy, refits from joint data, the mobility signatures."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import kinexplore.envs  # noqa: F401
from kinexplore.envs import Linkage, random_linkage
from kinexplore.envs.linkage_env import LinkageEnv
from kinexplore.identification import chain_model, identify

DEG = np.pi / 180


def _explore(env: LinkageEnv, pas, steps=150, amplitude=0.6, seed=0):
    """Gentle sinusoidal moves of the PAS joints; returns measured joint positions and infos."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, 4)
    period = env.world_config.control_period
    positions, infos = [], []
    for i in range(steps):
        move = amplitude * np.sin(2 * np.pi * i * period / 2.0 + phase)
        action = {"pas": np.array(pas), "move": move.astype(np.float32)}
        obs, _, term, trunc, info = env.step(action)
        assert not (term or trunc), info
        positions.append(obs["joint_pos"].astype(float))
        infos.append(info)
    return np.array(positions), infos


def _pas_for(linkage: Linkage):
    m = linkage.p + 1
    return [1] * m + [0] * (4 - m)


def _revolute_cases():
    rng = np.random.default_rng(11)
    cases = ["scissors", "glasses"]
    while len(cases) < 6:
        lk = random_linkage(rng, ("", "R", "RR"))
        cases.append(lk)
    return cases


@pytest.mark.parametrize("case", _revolute_cases(), ids=lambda c: c if isinstance(c, str)
                         else (c.structure or "rigid"))
def test_refit_from_joint_data_recovers_params(case):
    env = LinkageEnv(case, terminate_on_identified=False)
    env.reset(seed=5)
    linkage = env.linkage
    q, infos = _explore(env, _pas_for(linkage))
    z = env.robot.relative_pose(q)
    result = identify(z, linkage.structure, warn=False)
    model = chain_model(linkage.structure)
    err = model.parameter_errors(result.x, linkage.x)
    lengths = ~model.angle_params
    assert np.all(err[lengths] < 2e-3), dict(zip(model.param_names, err, strict=True))
    assert np.all(err[~lengths] < 1 * DEG), dict(zip(model.param_names, err, strict=True))
    # normal operation: constraint drift stays within 0.1 mm
    assert max(i["closure_drift"] for i in infos) <= 1e-4


def test_sliding_joint_closure_stays_within_a_tenth_of_a_mm():
    rng = np.random.default_rng(2)
    for seed in range(6):
        lk = random_linkage(rng, ("P", "RP", "PR"))
        env = LinkageEnv(lk, terminate_on_identified=False)
        env.reset(seed=seed)
        _, infos = _explore(env, _pas_for(lk), steps=100, amplitude=0.3)
        assert max(i["closure_drift"] for i in infos) <= 1e-4, lk


def _hold(env, pas, steps, move=None):
    q0 = env.world.joint_positions().copy()
    effort, force = [], []
    for _ in range(steps):
        mv = np.zeros(4, np.float32) if move is None else move
        obs, _, term, trunc, info = env.step({"pas": np.array(pas), "move": mv})
        effort.append(np.abs(env.world.effort).max())
        force.append(info["interaction_force"])
        if term or trunc:
            break
    return np.abs(env.world.joint_positions() - q0).max(), np.mean(effort), np.max(force)


def test_too_few_primary_joints_drift_under_disturbances():
    # scissors: m = 2; one PAS joint leaves a degree of freedom to the random pushes, whose
    # sum over a hold is itself random (one start in six here barely moves)
    loose, held = [], []
    for seed in range(6):
        for pas, out in (([1, 0, 0, 0], loose), ([1, 1, 0, 0], held)):
            env = LinkageEnv("scissors", terminate_on_identified=False)
            env.reset(seed=seed)
            out.append(_hold(env, pas, 100)[0])
    loose, held = np.array(loose), np.array(held)
    assert np.sum(loose > 0.02) >= 4, loose  # rad: visible
    assert np.median(loose) > 20 * np.median(held), (loose, held)


def test_too_many_primary_joints_raise_efforts_and_forces():
    move = np.array([0.3, -0.2, 0.8, 0.0], np.float32)
    right = LinkageEnv("scissors", terminate_on_identified=False)
    right.reset(seed=3)
    over = LinkageEnv("scissors", terminate_on_identified=False)
    over.reset(seed=3)
    _, eff_right, f_right = _hold(right, [1, 1, 0, 0], 15, move)
    _, eff_over, f_over = _hold(over, [1, 1, 1, 0], 15, move)
    assert eff_over > 5 * eff_right
    assert f_over > 5 * f_right


def test_damage_terminates_with_penalty():
    env = LinkageEnv("scissors", terminate_on_identified=False, damage_force=5.0,
                     damage_penalty=7.0)
    env.reset(seed=0)
    move = np.array([1.0, -1.0, 1.0, 1.0], np.float32)
    for _ in range(100):
        _, reward, term, trunc, info = env.step({"pas": np.ones(4, np.int8), "move": move})
        if term:
            break
    assert term and info["damaged"] and info["reward_terms"]["damage"] == -7.0


def test_physics_failure_truncates_with_flag():
    env = LinkageEnv("glasses", terminate_on_identified=False, drift_tolerance=1e-12)
    obs0, _ = env.reset(seed=0)
    obs, _, term, trunc, info = env.step({"pas": np.array([1, 1, 1, 0]),
                                          "move": np.full(4, 1.0, np.float32)})
    assert trunc and not term and "drift" in info["physics_failure"]
    assert env.observation_space.contains(obs)


def test_belief_improves_and_reward_terms_sum():
    env = gym.make("kinexplore/Scissors-v0", terminate_on_identified=False)
    env.reset(seed=0)
    _, infos = _explore(env.unwrapped, [1, 1, 0, 0], steps=120)
    total = sum(i["reward_terms"]["accuracy"] for i in infos)
    assert infos[-1]["belief_structure"] == "R"
    assert infos[-1]["estimate_error"] < 1e-3
    assert total == pytest.approx(10.0 * (0.25 - infos[-1]["estimate_error"]) / 0.25)
    for info in infos:
        assert sum(info["reward_terms"].values()) == pytest.approx(
            sum(info["reward_terms"][k] for k in ("accuracy", "force", "time", "damage",
                                                    "identification")))


def test_vision_reading_fills_every_slot_and_is_never_observed():
    from kinexplore.constants import PARAM_SLOTS

    for linkage in ("scissors", "glasses"):
        env = LinkageEnv(linkage, vision_noise=(0.01, 2 * DEG))
        obs, _ = env.reset(seed=0)
        reading = env._vision_reading()
        assert set(reading) == set(PARAM_SLOTS)  # no slot pattern tells the joint count
        assert np.all(obs["estimate"] == 0) and np.allclose(obs["structure_probs"],
                                                            obs["structure_probs"][0])


def test_pp_only_on_request():
    rng = np.random.default_rng(0)
    assert all(random_linkage(rng).structure != "PP" for _ in range(200))
    env = LinkageEnv("random", structures=("PP",), terminate_on_identified=False)
    env.reset(seed=0)
    assert env.linkage.structure == "PP" and "PP" in env.candidates


def test_joint_limits_hold():
    env = LinkageEnv("scissors", terminate_on_identified=False)
    env.reset(seed=0)
    lo, hi = env.linkage.joint_limits[0]
    for _ in range(200):
        env.step({"pas": np.array([1, 1, 0, 0]), "move": np.array([1, 1, 0, 0], np.float32)})
    q = env.world.object_joints()[0]
    assert lo - 0.02 <= q <= hi + 0.02


def test_dataclass_linkage_is_canonical():
    lk = Linkage("R", {"a0": 0.25, "a1": 0.25, "theta0": 2 * np.pi, "theta2": -np.pi},
                 ((-1.0, 1.0),), (0.0,))
    assert lk.params["theta0"] == pytest.approx(0.0) and lk.params["theta2"] == pytest.approx(np.pi)
    with pytest.raises(ValueError):
        dataclasses.replace(lk, nominal=(5.0,))
