"""The information bound holds: no recorded episode of any agent, the oracle included,
identifies before its seed's bound (benchmarks/results/bound/bound.json), and that record
describes the code (a few seeds recomputed)."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from kinexplore.agents.evaluation.bound import episode_bound, step_bound
from kinexplore.constants import RECORD_EPISODES, TEST_SEEDS_FROM
from kinexplore.envs.linkage import PRESETS
from kinexplore.envs.linkage_env import MODEL_ERROR, linkage_env_of
from kinexplore.envs.robot import default_robot
from kinexplore.envs.sensors import SensorNoise

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
LIMIT = RESULTS / "limit"
BOUND = json.loads((RESULTS / "bound" / "bound.json").read_text())["ids"]
REPORTS = {"summary.json"}
"""Files of a limit folder that hold no episodes."""
RECOMPUTED = (("kinexplore/LinkageHard-v1", 1_000_001), ("kinexplore/LinkageHard-v1", 1_000_003),
              ("kinexplore/Linkage-v0", 1_000_001))
"""Seeds whose bound is recomputed against the record (cheap ones: P and rigid objects)."""


def recorded_episodes(name: str) -> list[dict]:
    return [e for path in sorted((LIMIT / name).glob("*.json")) if path.name not in REPORTS
            for e in json.loads(path.read_text())["episodes"]]


LIMIT_NAMES = sorted(p.name for p in LIMIT.iterdir() if p.is_dir())


def test_the_record_covers_every_id_with_final_records():
    assert sorted(env.split("/")[-1] for env in BOUND) == LIMIT_NAMES
    for entry in BOUND.values():
        assert [r["seed"] for r in entry["seeds"]] == list(
            range(TEST_SEEDS_FROM, TEST_SEEDS_FROM + RECORD_EPISODES))


@pytest.mark.parametrize("name", LIMIT_NAMES)
def test_no_recorded_episode_identifies_before_its_bound(name):
    bound = {r["seed"]: r["steps"] for r in BOUND[f"kinexplore/{name}"]["seeds"]}
    episodes = [e for e in recorded_episodes(name) if e["success"]]
    assert episodes
    early = [(e["agent"], e["seed"], e["identified_step"], bound[e["seed"]]) for e in episodes
             if bound[e["seed"]] is None or e["identified_step"] < bound[e["seed"]]]
    assert not early, f"episodes identified before their seed's bound: {early}"


@pytest.mark.parametrize("env_id, seed", RECOMPUTED)
def test_the_record_describes_the_code(env_id, seed):
    env = gym.make(env_id)
    env.reset(seed=seed)
    b = episode_bound(linkage_env_of(env))
    env.close()
    row = next(r for r in BOUND[env_id]["seeds"] if r["seed"] == seed)
    assert (b.structure, b.steps, b.constant_steps) == (
        row["structure"], row["steps"], row["constant_steps"])


def test_the_bound_is_never_below_the_samples_a_claim_needs():
    robot = default_robot()
    scissors = PRESETS["scissors"]()
    start = np.array([0.1, -1.6, -0.1, 1.6])
    b = step_bound(robot, scissors, start, SensorNoise().position, MODEL_ERROR)
    assert b.steps is None or b.steps >= b.sample_steps
    noisier = step_bound(robot, scissors, start, 10 * SensorNoise().position, MODEL_ERROR)
    for name, steps in b.constant_steps.items():
        more = noisier.constant_steps[name]
        assert steps is not None and (more is None or more >= steps)


@pytest.mark.parametrize("start, std, error", [
    (np.zeros(3), 1e-4, MODEL_ERROR), (np.full(4, np.nan), 1e-4, MODEL_ERROR),
    (np.zeros(4), 0.0, MODEL_ERROR), (np.zeros(4), 1e-4, (-1.0, 0.0))])
def test_the_bound_refuses_bad_inputs(start, std, error):
    with pytest.raises(ValueError):
        step_bound(default_robot(), PRESETS["scissors"](), start, std, error)
