"""The oracle: the one privileged agent -- built only by the harness, marked in every record,
refused wherever an ordinary agent goes, and safe within the object's true limits."""

from __future__ import annotations

import copy
import csv
import json
import pickle

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import evaluate, make_agent, run_episode
from kinexplore.agents.evaluation.privileged import (
    ORACLE_NAME,
    PrivilegedAgentError,
    is_privileged,
    refuse_privileged,
)
from kinexplore.agents.evaluation.summary import format_table
from kinexplore.agents.oracle import ORACLE, Closure, Oracle, object_limits
from kinexplore.agents.records import UserError
from kinexplore.agents.shield import shielded_factory
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.cli.evaluate import resolve_agents, write_outputs
from kinexplore.identification.chain import DEFAULT_CANDIDATES

LINKAGE = "kinexplore/Linkage-v0"


def test_the_ordinary_factory_call_is_refused() -> None:
    env = gym.make(LINKAGE)
    robot = env.unwrapped.robot  # type: ignore[attr-defined]
    with pytest.raises(PrivilegedAgentError, match="privileged"):
        ORACLE(robot, seed=0, candidates=DEFAULT_CANDIDATES)
    with pytest.raises(PrivilegedAgentError, match="privileged"):
        ORACLE(robot)  # type: ignore[arg-type]
    with pytest.raises(PrivilegedAgentError, match="harness"):
        Oracle(robot)  # type: ignore[arg-type]
    with pytest.raises(PrivilegedAgentError):
        ORACLE(env)  # a wrapped environment is not the unwrapped one  # type: ignore[arg-type]
    assert issubclass(PrivilegedAgentError, TypeError) and issubclass(PrivilegedAgentError,
                                                                      UserError)


def test_only_make_agent_hands_it_the_environment() -> None:
    env = gym.make(LINKAGE)
    agent = make_agent(ORACLE, env, seed=3)
    assert isinstance(agent, Oracle) and agent.env is env.unwrapped and agent.privileged
    assert is_privileged(ORACLE)
    assert not any(is_privileged(f) for f in SCRIPTED_AGENTS.values())


def test_the_shield_and_ordinary_places_refuse_it() -> None:
    with pytest.raises(PrivilegedAgentError, match="the shield"):
        shielded_factory(ORACLE)  # type: ignore[arg-type]
    with pytest.raises(PrivilegedAgentError, match="training"):
        refuse_privileged(ORACLE, "training")
    refuse_privileged(SCRIPTED_AGENTS["random"], "training")  # an ordinary agent passes


def test_it_is_never_a_default_agent_and_is_resolved_by_name() -> None:
    assert ORACLE_NAME not in resolve_agents(None)
    assert ORACLE_NAME not in SCRIPTED_AGENTS
    assert resolve_agents([ORACLE_NAME]) == {ORACLE_NAME: ORACLE}
    with pytest.raises(UserError, match=ORACLE_NAME):  # the unknown-name error lists it
        resolve_agents(["no-such-agent"])


def test_parameters_are_checked() -> None:
    env = gym.make(LINKAGE).unwrapped
    with pytest.raises(ValueError, match="replan"):
        Oracle(env, replan=5, horizon=3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="load_margin"):
        Oracle(env, load_margin=1.5)  # type: ignore[arg-type]


def test_it_reads_the_objects_true_limits() -> None:
    env = gym.make(LINKAGE, damage_force=90.0, damage_torque=20.0).unwrapped
    env.reset(seed=4)
    limits = object_limits(env)  # type: ignore[arg-type]
    assert (limits.damage_force, limits.damage_torque) == (90.0, 20.0)
    assert limits.stops == tuple(tuple(s) for s in env.linkage.joint_limits)  # type: ignore


def test_the_closure_predicts_how_the_true_chain_follows_its_primary_joints() -> None:
    """Over a step of the simulated glasses driven by the true mobility's primary joints, the
    free arm joint and the object's joints move as the closure predicts from the primary
    joints' own motion (to 2 % of it), and the drive moves the object along the direction
    asked for at no more than the top speed."""
    env = gym.make("kinexplore/Glasses-v0").unwrapped
    env.reset(seed=0)
    closure = Closure(env)  # type: ignore[arg-type]
    world = env.world  # type: ignore[attr-defined]
    qa, qo = world.joint_positions(), world.object_joints()
    drive = closure.drive(qa, qo, np.array([0.0, 1.0]), 1.0)
    assert drive is not None
    subset, u, arm, obj = drive
    assert len(subset) == 3 and np.max(np.abs(u)) <= 1.0 + 1e-12
    assert obj[1] > 0.0 and abs(obj[0]) < 1e-9 * abs(obj[1])  # along the direction asked
    pas = np.zeros(4, dtype=bool)
    pas[list(subset)] = True
    velocity = np.where(pas, 0.0, 0.0)
    velocity[list(subset)] = u * env.robot.actuation.max_speed  # type: ignore[attr-defined]
    moved = copy.deepcopy(world)
    moved.step(pas, velocity, (np.inf, np.inf))
    dqa, dqo = moved.joint_positions() - qa, moved.object_joints() - qo
    # first order at the step's midpoint (second-order accurate over the step)
    predicted = closure.follow(qa + dqa / 2, qo + dqo / 2, subset, dqa[list(subset)])
    assert predicted is not None
    scale = float(np.max(np.abs(dqa)))
    assert scale > 5e-3  # it moved
    assert np.allclose(predicted[0], dqa, atol=0.02 * scale)
    assert np.allclose(predicted[1], dqo, atol=0.02 * scale)


def _episode(seed: int, env_id: str = LINKAGE, **env_kwargs: object):
    return run_episode(ORACLE, ORACLE_NAME, env_id, seed, env_kwargs=env_kwargs or None)


@pytest.mark.slow
def test_it_identifies_safely_and_every_record_says_privileged(tmp_path) -> None:
    episodes, summary = evaluate({ORACLE_NAME: ORACLE, "random": SCRIPTED_AGENTS["random"]},
                                 [LINKAGE], 4, seed=20000, progress=False)
    mine = [e for e in episodes if e.agent == ORACLE_NAME]
    assert all(e.privileged for e in mine) and not any(e.privileged for e in episodes
                                                       if e.agent == "random")
    assert all(e.success and not e.damaged for e in mine)
    rows = {r["agent"]: r for r in summary["rows"]}
    assert rows[ORACLE_NAME]["privileged"] and not rows["random"]["privileged"]
    table = format_table(summary)
    assert f"{ORACLE_NAME} *" in table and "privileged" in table
    write_outputs(tmp_path, episodes, {"episodes": [e.public() for e in episodes],
                                       "summary": summary})
    with open(tmp_path / "episodes.csv") as f:
        flags = {(r["agent"], r["privileged"]) for r in csv.DictReader(f)}
    assert flags == {(ORACLE_NAME, "True"), ("random", "False")}
    saved = json.loads((tmp_path / "results.json").read_text())
    assert all(e["privileged"] == (e["agent"] == ORACLE_NAME) for e in saved["episodes"])


@pytest.mark.slow
def test_it_stays_under_a_lower_true_threshold() -> None:
    """With the thresholds lowered to 60 N / 12 N m, the oracle reads them and keeps well under
    them (it plans under half of them in copies of the world), and still identifies."""
    for seed in (20001, 20009):  # an RP chain and a rigid bar
        e = _episode(seed, damage_force=60.0, damage_torque=12.0)
        assert not e.damaged and e.success
        assert max(e.peak_force / 60.0, e.peak_torque / 12.0) < 0.8


@pytest.mark.slow
def test_it_is_deterministic_and_picklable() -> None:
    assert pickle.loads(pickle.dumps(ORACLE)).privileged
    a, b = _episode(20004), _episode(20004)
    assert (a.identified_step, a.param_errors) == (b.identified_step, b.param_errors)
