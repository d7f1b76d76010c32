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
FLAT_ID = "kinexplore/LinkageFlat-v0"
RUN_NAME = ENV_ID.replace("/", "-")  # rl-zoo3's folder and file name for the environment
TRAIN_STEPS = 128
"""rl-zoo3 training steps in the test: two PPO rollouts of SMALL_PPO's n_steps."""
SMALL_PPO = ("n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1")
"""Overrides of the shipped file that make those steps two quick updates on one env."""
EVAL_STEPS = 20
"""Steps of the scored episode (a short budget: the test checks acceptance, not skill)."""


def run_name(env_id: str) -> str:
    """rl-zoo3's folder and file name for the environment ``env_id``."""
    return env_id.replace("/", "-")


def zoo_train(log_folder: Path, env_id: str = ENV_ID) -> Path:
    """Train with the shipped hyperparameter file through rl-zoo3's command line; the zip."""
    from kinexplore.agents.training.zoo import HYPERPARAMETERS

    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id,
           "--gym-packages", "kinexplore", "-conf", str(HYPERPARAMETERS), "-f", str(log_folder),
           "-n", str(TRAIN_STEPS), "-params", *SMALL_PPO, "--eval-freq", "-1",
           "--num-threads", "1", "--seed", "0", "--verbose", "0"]
    proc = subprocess.run(cmd, cwd=log_folder, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return log_folder / "ppo" / f"{run_name(env_id)}_1" / f"{run_name(env_id)}.zip"


def evaluate_json(capsys, agent: str) -> dict:
    code = main(["evaluate", "--agent", agent, "--env", ENV_ID, "--episodes", "1",
                 "--env-kwargs", json.dumps({"max_episode_steps": EVAL_STEPS}), "--json",
                 "--no-progress"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [ENV_ID, FLAT_ID])
def test_a_zip_trained_by_rl_zoo3_with_the_shipped_file_is_scored(tmp_path, capsys, env_id):
    pytest.importorskip("rl_zoo3")
    model = zoo_train(tmp_path, env_id)
    assert model.is_file() and not (model.parent / "config.json").exists()
    (episode,) = evaluate_json(capsys, str(model))["episodes"]
    assert episode["agent"] == run_name(env_id) and episode["env"] == ENV_ID
    assert episode["steps"] == EVAL_STEPS and episode["physics_failure"] == ""


def test_the_shipped_file_holds_the_linkage_recipes_ppo_settings():
    """The two ways to train PPO on Linkage-v0 use the same hyperparameters."""
    from kinexplore.agents.training.train_config import load_config
    from kinexplore.agents.training.zoo import HYPERPARAMETERS, WRAPPER

    zoo = dict(yaml.safe_load(HYPERPARAMETERS.read_text())[ENV_ID])
    recipe = load_config("linkage_ppo", {"n_envs": zoo["n_envs"]})  # its rollout, on its envs
    assert recipe.algo == "ppo" and recipe.env == ENV_ID
    assert zoo.pop("env_wrapper") == [{WRAPPER: {"shield": recipe.shield}}]
    assert zoo.pop("policy") == "MlpPolicy"
    assert zoo.pop("n_timesteps") == recipe.timesteps and zoo.pop("n_envs") == recipe.n_envs
    assert zoo == recipe.algo_kwargs()


def test_the_shipped_file_has_the_same_settings_for_every_id_and_flat_id():
    """rl-zoo3 finds hyperparameters for every registered kinexplore id: the package's wrappers
    on each, the same values without them on each flat id (Box spaces already)."""
    from kinexplore.agents.training.zoo import HYPERPARAMETERS
    from kinexplore.envs.registration import ENTRY_POINT

    zoo = yaml.safe_load(HYPERPARAMETERS.read_text())
    registered = {i: bool(spec.kwargs.get("flat")) for i, spec in gym.registry.items()
                  if spec.entry_point == ENTRY_POINT}
    assert set(registered) == set(zoo) and sum(registered.values()) >= 3
    unwrapped = {k: v for k, v in zoo[ENV_ID].items() if k != "env_wrapper"}
    for env_id, flat in registered.items():
        assert zoo[env_id] == (unwrapped if flat else zoo[ENV_ID]), env_id


def test_a_flat_id_gives_what_the_training_wrappers_give():
    """Why a flat-id run needs no env_wrapper to be scored: its spaces and observations are the
    wrappers' (with the file's shaping, none), step by step."""
    from kinexplore.agents.training.zoo import training_wrappers

    flat = gym.make(FLAT_ID)
    wrapped = training_wrappers(gym.make(ENV_ID), shield=False)
    assert flat.observation_space == wrapped.observation_space
    assert flat.action_space == wrapped.action_space
    a, _ = flat.reset(seed=5)
    b, _ = wrapped.reset(seed=5)
    np.testing.assert_array_equal(a, b)
    action = np.full(flat.action_space.shape, 0.3, dtype=flat.action_space.dtype)
    for _ in range(3):
        a, ra, *_ = flat.step(action)
        b, rb, *_ = wrapped.step(action)
        np.testing.assert_array_equal(a, b)
        assert ra == rb


def test_a_flat_id_model_with_its_rl_zoo3_run_record_is_scored(tmp_path, capsys):
    """A PPO zip as rl-zoo3 saves it for a flat id (no env_wrapper in its record) is scored."""
    sb3 = pytest.importorskip("stable_baselines3")
    from kinexplore.agents.training.zoo import HYPERPARAMETERS

    name = run_name(FLAT_ID)
    record = tmp_path / name
    record.mkdir()
    config = yaml.safe_load(HYPERPARAMETERS.read_text())[FLAT_ID]
    assert "env_wrapper" not in config
    (record / "config.yml").write_text(yaml.safe_dump(config))
    (record / "args.yml").write_text(yaml.safe_dump(
        {"algo": "ppo", "env": FLAT_ID, "env_kwargs": None}))
    model = tmp_path / f"{name}.zip"
    sb3.PPO("MlpPolicy", gym.make(FLAT_ID), n_steps=64, batch_size=32, seed=0,
            device="cpu").save(str(model))
    (episode,) = evaluate_json(capsys, str(model))["episodes"]
    assert episode["agent"] == name and episode["steps"] == EVAL_STEPS
    assert not episode["shielded"]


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
    "flat_with_wrapper": (zoo_config(), {"env": FLAT_ID}, "no env_wrapper"),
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
