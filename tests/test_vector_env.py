"""The native vector env: Gymnasium's vector contract, and the same trajectories as separate
envs (its physics is batched in one pymunk Space)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, iterate

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.envs.linkage_env import LinkageEnv
from kinexplore.envs.registration import ENV_IDS
from kinexplore.envs.vector import LinkageVectorEnv

BREAKABLE = {"damage_force": 20.0, "damage_torque": 2.5}
"""Damage thresholds (N, N m) below the peaks random actions reach (about 30 N and 3 N m, the
median step loads 10 N and 1 N m), so that episodes end by damage within a few dozen steps.
The step budget is left at the registration's 500: rl_zoo3, which other tests import, patches
Gymnasium's TimeLimit (an extra info key, no truncation when the last step also terminates),
so budget truncation is checked against an unwrapped env below instead."""


def env_info(infos: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s info dict out of a batched one (the ``_key`` masks say what it gave)."""
    out = {}
    for key, value in infos.items():
        if key.startswith("_") or not infos[f"_{key}"][i]:
            continue
        out[key] = env_info(value, i) if isinstance(value, dict) else value[i]
    return out


def reference_run(env_id: str, n: int, seed: int, actions: list[dict[str, np.ndarray]],
                  kwargs: dict[str, Any]) -> list[tuple]:
    """n separate ``gym.make`` envs seeded ``seed + i``, stepped with ``actions`` under
    Gymnasium 1.x's next-step autoreset: per step, each env's (obs, reward, terminated,
    truncated, info)."""
    envs = [gym.make(env_id, **kwargs) for _ in range(n)]
    first = [env.reset(seed=seed + i) for i, env in enumerate(envs)]
    done = [False] * n
    out: list[tuple] = [tuple(first)]
    for batch in actions:
        row = []
        for i, (env, action) in enumerate(zip(envs, batch, strict=True)):
            if done[i]:
                obs, info = env.reset()
                row.append((obs, 0.0, False, False, info))
                done[i] = False
            else:
                result = env.step(action)
                row.append(result)
                done[i] = bool(result[2] or result[3])
        out.append(tuple(row))
    return out


@pytest.mark.parametrize("batch_physics", [True, False], ids=["one-space", "own-spaces"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_trajectories_as_separate_envs(env_id: str, batch_physics: bool) -> None:
    n, steps, seed = 3, 30, 11
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        batch_physics=batch_physics, **BREAKABLE)
    assert isinstance(venv, LinkageVectorEnv)
    venv.action_space.seed(seed)
    actions = [list(iterate(venv.action_space, venv.action_space.sample()))
               for _ in range(steps)]
    expected = reference_run(env_id, n, seed, actions, BREAKABLE)
    obs, infos = venv.reset(seed=seed)
    got = [(obs, infos)]
    for batch in actions:
        action = {k: np.stack([a[k] for a in batch]) for k in batch[0]}
        got.append(venv.step(action))
    ends = {"damaged": 0, "reset": 0}
    for t, (want_row, result) in enumerate(zip(expected, got, strict=True)):
        obs, infos = result[0], result[-1]
        for i, want in enumerate(want_row):
            for key, value in want[0].items():
                np.testing.assert_array_equal(obs[key][i], value, err_msg=f"{t} {i} {key}")
            assert env_info(infos, i) == want[-1], (t, i)
            if len(want) == 5:
                assert (result[1][i], result[2][i], result[3][i]) == want[1:4], (t, i)
                ends["damaged"] += bool(want[-1].get("damaged"))
                ends["reset"] += t > 0 and "reward_terms" in want[-1] and not want[-1][
                    "reward_terms"]  # a reset's info has no reward terms
    assert ends["damaged"] and ends["reset"], ends  # episodes ended and envs were reset
    venv.close()


def test_the_step_budget_truncates_and_the_next_step_resets() -> None:
    kwargs = {"linkage": "scissors", "damage_force": 1e9, "damage_torque": 1e9,
              "terminate_on_identified": False}
    venv = LinkageVectorEnv(2, max_episode_steps=3, **kwargs)
    alone = LinkageEnv(**kwargs)  # env 1 of the vector env, without any step budget
    venv.reset(seed=[4, 7])
    alone.reset(seed=7)
    action = {"pas": np.ones((2, 4), np.int8), "move": np.full((2, 4), 0.2, np.float32)}
    for t in range(3):
        _, reward, terminated, truncated, _ = venv.step(action)
        want = alone.step({k: v[1] for k, v in action.items()})
        assert reward[1] == want[1] and not terminated.any()
        assert list(truncated) == [t == 2, t == 2]
    obs, reward, terminated, truncated, infos = venv.step(action)  # the autoreset
    first, _ = alone.reset()
    np.testing.assert_array_equal(obs["joint_pos"][1], first["joint_pos"])
    assert list(reward) == [0.0, 0.0] and not (terminated.any() or truncated.any())
    assert infos["reward_terms"] == {}  # both infos are a reset's: no reward terms
    _, _, _, truncated, _ = venv.step(action)
    assert not truncated.any()  # the budget counts from the reset


def test_vector_contract() -> None:
    venv = gym.make_vec("kinexplore/Scissors-v0", num_envs=2,
                        vectorization_mode="vector_entry_point")
    assert isinstance(venv, VectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    single = gym.make("kinexplore/Scissors-v0")
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == batch_space(single.observation_space, 2)
    assert venv.action_space == batch_space(single.action_space, 2)
    obs, _ = venv.reset(seed=[5, 9])
    assert venv.observation_space.contains(obs)
    again, _ = single.reset(seed=9)
    np.testing.assert_array_equal(obs["joint_pos"][1], again["joint_pos"])
    venv.step(venv.action_space.sample())
    mask = np.array([False, True])
    part, infos = venv.reset(seed=[None, 9], options={"reset_mask": mask})
    np.testing.assert_array_equal(part["joint_pos"][1], again["joint_pos"])
    assert list(infos["_n_samples"]) == [False, True]
    with pytest.raises(ValueError):
        venv.reset(seed=[1, 2, 3])
    venv.close()


def test_a_damaged_chain_stops_alone() -> None:
    """Damage stops that chain's step at its substep; the other chain runs all substeps."""
    venv = LinkageVectorEnv(2, linkage="scissors", batch_physics=True, damage_force=1e9,
                            damage_torque=1e9)
    venv.reset(seed=0)
    venv.envs[0].damage_force = 1e-6  # any load breaks env 0
    action = {"pas": np.ones((2, 4), np.int8), "move": np.full((2, 4), 0.5, np.float32)}
    _, _, terminated, _, infos = venv.step(action)
    assert list(terminated) == [True, False]
    assert list(infos["damaged"]) == [True, False]
    worlds = [env.world for env in venv.envs]
    assert worlds[0] is not None and worlds[1] is not None
    assert worlds[0].damaged_substep == 0
    assert worlds[1].time == pytest.approx(worlds[1].config.control_period)
    assert worlds[0].time == pytest.approx(worlds[0].config.dt)


def test_a_batched_world_refuses_its_own_step() -> None:
    venv = LinkageVectorEnv(2, linkage="glasses", batch_physics=True)
    venv.reset(seed=1)
    venv.step(venv.action_space.sample())
    world = venv.envs[0].world
    assert world is not None
    with pytest.raises(RuntimeError, match="WorldBatch"):
        world.step(np.ones(4, bool), np.zeros(4))
