"""rl-zoo3 trains with the package's wrappers (the shipped hyperparameter file) and
``kinexplore evaluate`` scores the zip it produces, reading rl-zoo3's own run record; runs it
cannot score are refused with one line."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from kinexplore.cli import main

from conftest import one_line_error

yaml = pytest.importorskip("yaml")

ENV_ID = "kinexplore/Linkage-v0"
RUN_NAME = ENV_ID.replace("/", "-")  # rl-zoo3's folder and file name for the environment
TRAIN_STEPS = 128
"""rl-zoo3 training steps in the test: two PPO rollouts of SMALL_PPO's n_steps."""
SMALL_PPO = ("n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1")
"""Overrides of the shipped file that make those steps two quick updates on one env."""
EVAL_STEPS = 20
"""Steps of the scored episode (a short budget: the test checks acceptance, not skill)."""


def zoo_train(log_folder: Path) -> Path:
    """Train with the shipped hyperparameter file through rl-zoo3's command line; the zip."""
    from kinexplore.agents.training.zoo import HYPERPARAMETERS

    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID,
           "--gym-packages", "kinexplore", "-conf", str(HYPERPARAMETERS), "-f", str(log_folder),
           "-n", str(TRAIN_STEPS), "-params", *SMALL_PPO, "--eval-freq", "-1",
           "--num-threads", "1", "--seed", "0", "--verbose", "0"]
    proc = subprocess.run(cmd, cwd=log_folder, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return log_folder / "ppo" / f"{RUN_NAME}_1" / f"{RUN_NAME}.zip"


def evaluate_json(capsys, agent: str) -> dict:
    code = main(["evaluate", "--agent", agent, "--env", ENV_ID, "--episodes", "1",
                 "--env-kwargs", json.dumps({"max_episode_steps": EVAL_STEPS}), "--json",
                 "--no-progress"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


@pytest.mark.slow
def test_a_zip_trained_by_rl_zoo3_with_the_shipped_file_is_scored(tmp_path, capsys):
    pytest.importorskip("rl_zoo3")
    model = zoo_train(tmp_path)
    assert model.is_file() and not (model.parent / "config.json").exists()
    (episode,) = evaluate_json(capsys, str(model))["episodes"]
    assert episode["agent"] == RUN_NAME and episode["env"] == ENV_ID
    assert episode["steps"] == EVAL_STEPS and episode["physics_failure"] == ""


def test_the_shipped_file_holds_the_linkage_recipes_ppo_settings():
    """The two ways to train PPO on Linkage-v0 use the same hyperparameters."""
    from kinexplore.agents.training.train_config import load_config
    from kinexplore.agents.training.zoo import HYPERPARAMETERS, WRAPPER

    zoo = dict(yaml.safe_load(HYPERPARAMETERS.read_text())[ENV_ID])
    recipe = load_config("linkage_ppo", {})
    assert recipe.algo == "ppo" and recipe.env == ENV_ID
    assert zoo.pop("env_wrapper") == [{WRAPPER: {"shield": recipe.shield}}]
    assert zoo.pop("policy") == "MlpPolicy"
    assert zoo.pop("n_timesteps") == recipe.timesteps and zoo.pop("n_envs") == recipe.n_envs
    assert zoo == recipe.algo_kwargs()


def test_the_shipped_file_has_the_same_settings_for_every_id():
    """rl-zoo3 finds hyperparameters for every kinexplore id that takes the package's wrappers
    (the flat variants have Box spaces already)."""
    from kinexplore.agents.training.zoo import HYPERPARAMETERS
    from kinexplore.envs.registration import ENTRY_POINT

    zoo = yaml.safe_load(HYPERPARAMETERS.read_text())
    ids = {i for i, spec in gym.registry.items()
           if spec.entry_point == ENTRY_POINT and not spec.kwargs.get("flat")}
    assert len(ids) >= 3 and ids <= set(zoo)
    assert all(zoo[i] == zoo[ENV_ID] for i in ids)


def write_run(folder: Path, config: dict, args: dict | None = None) -> str:
    """An rl-zoo3 run folder (record and an SB3-shaped zip) written by hand."""
    record = folder / RUN_NAME
    record.mkdir(parents=True)
    (record / "config.yml").write_text(yaml.safe_dump(config))
    (record / "args.yml").write_text(yaml.safe_dump(
        {"algo": "ppo", "env": ENV_ID, "env_kwargs": None, **(args or {})}))
    model = folder / f"{RUN_NAME}.zip"
    with zipfile.ZipFile(model, "w") as archive:
        archive.writestr("data", "{}")
    return str(model)


def zoo_config(**changes) -> dict:
    from kinexplore.agents.training.zoo import WRAPPER

    return {"policy": "MlpPolicy", "env_wrapper": [{WRAPPER: {"shield": True}}], **changes}


def test_the_record_rebuilds_the_observation_and_action_the_policy_trained_on(tmp_path):
    from kinexplore.agents.shield import ShieldedActions
    from kinexplore.agents.training.observation import rebuild_dict_space
    from kinexplore.agents.training.zoo import read_zoo_run, training_wrappers
    from kinexplore.envs.wrappers import ObservationScaler

    # candidates and the torque limit change the observation's size and bounds
    env_kwargs = {"candidates": ["R", "P", "RR"], "physics": {"torque_limit": 6.0}}
    model = write_run(tmp_path, zoo_config(env_kwargs=env_kwargs))
    record = read_zoo_run(model)
    assert record is not None
    assert (record["algo"], record["shield"], record["env_kwargs"]) == ("ppo", True, env_kwargs)
    assert record["observation"] == {"n_candidates": 3, "max_effort": 12.0}
    scaler = ObservationScaler(rebuild_dict_space(record["observation"]))

    raw = gym.make(ENV_ID, **env_kwargs)
    trained = training_wrappers(gym.make(ENV_ID, **env_kwargs), shield=True)
    assert trained.observation_space == scaler.space
    assert trained.action_space.shape == (8,)
    assert any(isinstance(w, ShieldedActions) for w in wrappers_of(trained))
    seen, _ = trained.reset(seed=3)
    obs, _ = raw.reset(seed=3)
    np.testing.assert_array_equal(scaler(obs), seen)
    assert read_zoo_run(tmp_path / "elsewhere" / "model.zip") is None


def wrappers_of(env: gym.Env) -> list[gym.Env]:
    out = []
    while isinstance(env, gym.Wrapper):
        out.append(env)
        env = env.env
    return out


UNSCORABLE = {
    "foreign_wrapper": (zoo_config(env_wrapper="rl_zoo3.wrappers.TimeFeatureWrapper"), {},
                        "TimeFeatureWrapper"),
    "extra_wrapper": (zoo_config(env_wrapper=[
        "kinexplore.agents.training.zoo.training_wrappers",
        "rl_zoo3.wrappers.TimeFeatureWrapper"]), {}, "alone"),
    "no_wrapper": (zoo_config(env_wrapper=None), {}, "env_wrapper"),
    "normalize": (zoo_config(normalize=True), {}, "normalize"),
    "frame_stack": (zoo_config(frame_stack=4), {}, "frame_stack"),
    "bad_shaping": (zoo_config(env_wrapper=[
        {"kinexplore.agents.training.zoo.training_wrappers": {"shield": True, "loudness": 1}}]), {},
        "loudness"),
    "contrib_algo": (zoo_config(), {"algo": "tqc"}, "tqc"),
    "foreign_env": (zoo_config(), {"env": "CartPole-v1"}, "CartPole-v1"),
}


@pytest.mark.parametrize("kind", sorted(UNSCORABLE))
def test_runs_evaluate_cannot_reproduce_are_one_line_and_exit_2(tmp_path, capsys, kind):
    pytest.importorskip("stable_baselines3")
    config, args, reason = UNSCORABLE[kind]
    model = write_run(tmp_path, config, args)
    code = main(["evaluate", "--agent", model, "--episodes", "1"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    line = one_line_error(captured)
    assert model in line and reason in line


def test_two_run_records_beside_a_zip_are_refused(tmp_path):
    from kinexplore.agents.training.zoo import ZooRunError, read_zoo_run

    model = write_run(tmp_path, zoo_config())
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "args.yml").write_text(yaml.safe_dump({"algo": "ppo"}))
    with pytest.raises(ZooRunError, match="several rl-zoo3 run records"):
        read_zoo_run(model)
