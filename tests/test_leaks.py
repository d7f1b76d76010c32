"""Structurally, an agent cannot reach the hidden linkage: the harness builds it from the public
robot model, its own seed, the candidate structures and the public prior (the distribution,
never the draw), and hands it observations; nothing
reachable from any of these is the environment, its world, its linkage, its identifier or its
random generator."""

from __future__ import annotations

import gc
import types
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
import pytest

from kinexplore.agents.evaluation.harness import evaluate, run_episode
from kinexplore.baselines.contract import agent_seed
from kinexplore.baselines.random_agent import RandomAgent
from kinexplore.envs.dynamics import ObjectDynamics
from kinexplore.envs.linkage import Linkage
from kinexplore.envs.linkage_env import LinkageEnv
from kinexplore.envs.prior import PublicPrior
from kinexplore.envs.world import World
from kinexplore.identification.kinematics import DualArmRobot
from kinexplore.identification.online import OnlineIdentifier

HIDDEN = (gym.Env, LinkageEnv, World, Linkage, ObjectDynamics, OnlineIdentifier, pymunk.Space,
          pymunk.Body, np.random.Generator, np.random.SeedSequence)
"""What holds or draws the hidden linkage: none of it may be reachable from an agent."""

OPAQUE = (types.ModuleType, type, types.FunctionType, types.BuiltinFunctionType, types.CodeType,
          types.MethodType)
"""Not walked into: modules, classes and functions lead to the whole interpreter (an agent that
imports the harness can of course find anything; what it is handed must not)."""


def reachable(*roots: Any, limit: int = 200_000) -> list[Any]:
    """Every object reachable from ``roots`` through references, modules, classes and
    functions not entered."""
    seen: dict[int, Any] = {}
    todo = list(roots)
    while todo and len(seen) < limit:
        obj = todo.pop()
        if id(obj) in seen:
            continue
        seen[id(obj)] = obj
        if isinstance(obj, OPAQUE):
            continue
        todo.extend(gc.get_referents(obj))
    assert len(seen) < limit, "the walk did not finish"
    return list(seen.values())


def hidden_among(objects: list[Any]) -> list[str]:
    return sorted({type(o).__name__ for o in objects if isinstance(o, HIDDEN)})


class Snoop(RandomAgent):
    """Random exploration that records everything reachable from what it was handed."""

    handed: list[dict[str, Any]] = []

    def __init__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = (), prior: PublicPrior | None = None) -> None:
        super().__init__(robot, seed=seed, candidates=candidates, prior=prior)
        Snoop.handed.append({"robot": robot, "seed": seed, "candidates": candidates,
                             "prior": prior, "observations": []})

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        Snoop.handed[-1]["observations"].append(observation)
        return super().predict(observation, state, episode_start, deterministic)


@pytest.fixture
def snoop():
    Snoop.handed = []
    yield Snoop
    Snoop.handed = []


def test_the_walk_finds_what_is_hidden():
    env = gym.make("kinexplore/Scissors-v0")
    env.reset(seed=0)
    assert {"LinkageEnv", "Linkage", "World"} <= set(hidden_among(reachable(env)))
    assert "Linkage" in hidden_among(reachable({"leak": env.unwrapped.linkage}))


def test_an_agent_is_handed_the_public_model_its_own_seed_and_observations(snoop):
    run_episode(snoop, "snoop", "kinexplore/Glasses-v0", seed=11, max_steps=5)
    (handed,) = snoop.handed
    assert type(handed["robot"]) is DualArmRobot
    assert handed["seed"] == agent_seed(11) != 11  # never the episode's seed
    assert all(isinstance(c, str) for c in handed["candidates"])
    assert type(handed["prior"]) is PublicPrior and handed["prior"].structures == ("RR",)
    obs = handed["observations"]
    assert len(obs) == 5
    space = gym.make("kinexplore/Glasses-v0").observation_space
    assert all(set(o) == set(space.spaces) and all(isinstance(v, np.ndarray) for v in o.values())
               for o in obs)


def test_nothing_an_agent_is_handed_reaches_the_hidden_linkage(snoop):
    evaluate({"snoop": snoop}, ["kinexplore/Linkage-v0", "kinexplore/Scissors-v0"], 2, seed=5,
             progress=False, max_steps=8)
    assert len(snoop.handed) == 4
    for handed in snoop.handed:
        found = reachable(handed["robot"], handed["seed"], handed["candidates"],
                          handed["prior"], *handed["observations"])
        assert hidden_among(found) == []


@pytest.mark.parametrize("env_id", ["kinexplore/Linkage-v0", "kinexplore/LinkageHard-v1"])
def test_the_prior_is_the_distribution_never_the_draw(env_id):
    env = gym.make(env_id)
    priors, objects = [], []
    for seed in range(4):
        env.reset(seed=seed)
        priors.append(env.unwrapped.prior)
        objects.append((env.unwrapped.linkage, env.unwrapped.dynamics))
    assert len({id(p) for p in priors}) == 1  # one prior, whatever was drawn
    assert len({str(o) for o in objects}) == 4  # from four different objects
    assert hidden_among(reachable(priors[0])) == []
