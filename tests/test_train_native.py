"""``kinexplore train --vec-env native``: SB3 trains on the native vector env, which plays the
episodes a DummyVecEnv of training envs plays."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from kinexplore import cli  # noqa: E402
from kinexplore.agents.training.train import read_evaluations  # noqa: E402
from kinexplore.agents.training.train_env import RewardShaping, make_training_env  # noqa: E402
from kinexplore.agents.training.vec_env import NativeVecEnv  # noqa: E402
from kinexplore.envs.vector import LinkageVectorEnv  # noqa: E402

SCISSORS = "kinexplore/Scissors-v0"
SHORT = {"max_episode_steps": 15}
"""Episodes of 15 steps, so that SB3's reset at an episode's end is exercised."""


def test_native_adapter_plays_the_dummy_vec_envs_episodes():
    shaping = RewardShaping(information_weight=1.0, load_penalty_weight=1.0,
                            load_penalty_start=0.5, excursion_weight=1.0, shield=True)
    n, seed = 2, 4
    dummy = make_vec_env(lambda: make_training_env(SCISSORS, SHORT, shaping=shaping),
                         n_envs=n, seed=seed, vec_env_cls=DummyVecEnv)
    native = NativeVecEnv.from_id(SCISSORS, n, SHORT, shaping=shaping)
    native.seed(seed)
    assert native.observation_space == dummy.observation_space
    assert native.action_space == dummy.action_space
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(40):
        actions = rng.uniform(-1, 1, (n, 8)).astype(np.float32)
        got, want = native.step(actions), dummy.step(actions)
        for a, b in zip(got[:3], want[:3], strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(got[3], want[3], strict=True):
            assert a["reward_terms"] == b["reward_terms"]
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "terminal_observation" in b:
                np.testing.assert_array_equal(a["terminal_observation"],
                                              b["terminal_observation"])
                ends += 1
    assert ends >= n  # every env finished an episode and was reset
    native.close()
    dummy.close()


def test_a_tiny_training_run_through_the_native_vector_env(tmp_path):
    config = tmp_path / "tiny.json"
    config.write_text(json.dumps({"eval_every": 256, "eval_episodes": 1,
                                  "checkpoint_every": 256, "env_kwargs": {"max_episode_steps": 40},
                                  "hyperparameters": {"n_steps": 64, "batch_size": 64,
                                                      "n_epochs": 1}}))
    out = tmp_path / "run"
    code = cli.main(["train", "--env", SCISSORS, "--timesteps", "256", "--seed", "1",
                     "--n-envs", "2", "--vec-env", "native", "--out", str(out),
                     "--config", str(config), "--no-progress"])
    assert code == 0
    assert (out / "model.zip").is_file()
    assert json.loads((out / "config.json").read_text())["vec_env"] == "native"
    assert read_evaluations(out)[-1]["timesteps"] == 256


def test_from_id_makes_the_native_vector_env_or_says_there_is_none():
    native = NativeVecEnv.from_id(SCISSORS, 2)
    assert native.num_envs == 2 and isinstance(native.venv, LinkageVectorEnv)
    assert native.reset().shape == (2, 37)
    with pytest.raises(TypeError, match="no native vector env"):
        NativeVecEnv.from_id(SCISSORS, 2, {"flat": True})  # already flat: not a LinkageVectorEnv

