"""Training recipes are validated deltas over one base config (TrainConfig.default_config)."""

from __future__ import annotations

import copy
import inspect
import json
from dataclasses import asdict
from pathlib import Path

import pytest

from kinexplore.agents.evaluation.parallel import cpu_count
from kinexplore.agents.training.train_config import (
    AUTO,
    DEFAULT_HYPERPARAMETERS,
    HYPERPARAMETERS,
    POLICY_KWARGS,
    PPO_ROLLOUT,
    ConfigError,
    TrainConfig,
    config_from_values,
    load_config,
    update_config,
)
from kinexplore.envs.registration import TIER_IDS, kinexplore_specs

RECIPES = Path(__file__).resolve().parent.parent / "agents" / "training" / "configs"

# agents/training/configs/linkage_ppo.json as it was when every recipe restated every key.
LINKAGE_PPO_IN_FULL = {
    "algo": "ppo", "env": "kinexplore/Linkage-v0", "timesteps": 300000, "seed": 0, "n_envs": 4,
    "vec_env": "dummy",
    "hyperparameters": {"learning_rate": 0.0003, "n_steps": 512, "batch_size": 256,
                        "n_epochs": 10, "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2,
                        "ent_coef": 0.0,
                        "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -0.5}},
    "checkpoint_every": 100000, "eval_every": 50000, "eval_episodes": 5, "eval_seed": 1000,
    "torch_threads": 1,
}


def test_shipped_recipe_is_a_delta_with_the_full_recipes_effective_config():
    # the effective config the full recipe gave: its fields, hyperparameters over the defaults
    before = {**asdict(TrainConfig(**LINKAGE_PPO_IN_FULL)),
              "hyperparameters": {**DEFAULT_HYPERPARAMETERS["ppo"],
                                  **LINKAGE_PPO_IN_FULL["hyperparameters"]}}
    # on the full recipe's 4 envs in one process (the default now is every core, subprocesses)
    config = load_config("linkage_ppo", {"n_envs": 4, "vec_env": "dummy"})
    assert config.to_json() == before
    assert config.resolved() == TrainConfig(**LINKAGE_PPO_IN_FULL)
    shipped = json.loads((RECIPES / "linkage_ppo.json").read_text())
    assert "_comment" in shipped
    base = TrainConfig.default_config()
    delta = {k: v for k, v in shipped.items() if not k.startswith("_")}
    assert {k for k, v in delta.items() if v == base[k]} == set()  # restates nothing
    assert delta["hyperparameters"] == {"policy_kwargs": {"log_std_init": -0.5}}


def test_every_shipped_recipe_changes_only_what_differs_from_the_base():
    for path in sorted(RECIPES.glob("*.json")):
        delta = {k: v for k, v in json.loads(path.read_text()).items() if not k.startswith("_")}
        base = TrainConfig.default_config(delta.get("algo", "ppo"))
        restated = [k for k, v in delta.items() if k != "hyperparameters" and v == base[k]]
        restated += [f"hyperparameters.{k}" for k, v in delta.get("hyperparameters", {}).items()
                     if v == base["hyperparameters"].get(k)]
        assert not restated, f"{path.name} restates the base's {restated}"


def test_empty_delta_is_the_base():
    config = config_from_values({}, {})
    assert config == TrainConfig(**TrainConfig.default_config())
    n_steps = -(-PPO_ROLLOUT // cpu_count())  # from the rollout, over one env per core
    assert config.algo_kwargs() == {**DEFAULT_HYPERPARAMETERS["ppo"], "n_steps": n_steps}
    base = TrainConfig.default_config()
    assert config.to_json() == {**base, "hyperparameters": config.algo_kwargs()}


def test_delta_merges_hyperparameters_and_policy_kwargs_key_by_key():
    config = config_from_values({"timesteps": 5000, "hyperparameters": {
        "gamma": 0.9, "policy_kwargs": {"log_std_init": -1.0}}}, {})
    kwargs = config.algo_kwargs()
    assert kwargs["gamma"] == 0.9
    assert kwargs["n_steps"] * config.env_count() >= PPO_ROLLOUT  # the base's rollout
    assert kwargs["policy_kwargs"] == {"net_arch": [64, 64], "log_std_init": -1.0}
    assert config.timesteps == 5000 and config.env == TrainConfig().env
    assert config.to_json()["hyperparameters"] == kwargs  # saved in full
    assert DEFAULT_HYPERPARAMETERS["ppo"]["policy_kwargs"] == {"net_arch": [64, 64]}  # untouched


def test_overrides_apply_over_the_recipe_and_none_leaves_it():
    config = load_config("linkage_ppo", {"timesteps": 4096, "seed": None, "n_envs": 2})
    assert (config.timesteps, config.seed, config.n_envs) == (4096, 0, 2)
    assert config.env == "kinexplore/Linkage-v0"


def test_changing_the_algorithm_starts_from_its_base_hyperparameters():
    config = config_from_values({"algo": "sac", "hyperparameters": {"buffer_size": 1000}}, {})
    assert config.algo_kwargs() == {**DEFAULT_HYPERPARAMETERS["sac"], "buffer_size": 1000}
    ppo = TrainConfig.default_config()
    assert update_config(ppo, {"algo": "sac"})["hyperparameters"] == DEFAULT_HYPERPARAMETERS["sac"]
    assert ppo == TrainConfig.default_config()  # the config updated is left as it was


@pytest.mark.parametrize("delta, unknown, known", [
    ({"timestep": 1000}, "timestep", "timesteps"),
    ({"learning_rate": 1.0}, "learning_rate", "hyperparameters"),
    ({"hyperparameters": {"n_step": 64}}, "hyperparameters.n_step", "n_steps"),
    ({"hyperparameters": {"policy_kwargs": {"netarch": [8]}}},
     "hyperparameters.policy_kwargs.netarch", "net_arch"),
    ({"algo": "sac", "hyperparameters": {"n_epochs": 3}}, "hyperparameters.n_epochs",
     "buffer_size"),
])
def test_unknown_key_anywhere_names_it_and_the_known_keys(delta, unknown, known):
    with pytest.raises(ValueError, match="unknown config keys") as err:
        config_from_values(delta, {})
    message = str(err.value)
    assert unknown in message and "known keys" in message and known in message


@pytest.mark.parametrize("delta, key", [
    ({"timesteps": "1000"}, "timesteps"),
    ({"seed": 1.5}, "seed"),
    ({"shield": 1}, "shield"),
    ({"information_weight": True}, "information_weight"),
    ({"env_kwargs": []}, "env_kwargs"),
    ({"hyperparameters": [1]}, "hyperparameters"),
    ({"hyperparameters": {"gamma": "0.9"}}, "hyperparameters.gamma"),
    ({"hyperparameters": {"policy_kwargs": {"net_arch": 64}}},
     "hyperparameters.policy_kwargs.net_arch"),
])
def test_a_value_of_the_wrong_kind_is_a_value_error_naming_its_key(delta, key):
    with pytest.raises(ValueError, match=f"config key {key} must be"):
        config_from_values(delta, {})


def test_whole_numbers_are_numbers_and_null_is_allowed_where_sb3_takes_none():
    config = config_from_values({"information_weight": 1, "hyperparameters": {
        "gamma": 1, "target_kl": None}}, {})
    assert config.information_weight == 1 and config.algo_kwargs()["target_kl"] is None


def test_every_base_hyperparameter_is_in_the_schema():
    for algo, defaults in DEFAULT_HYPERPARAMETERS.items():
        assert set(defaults) <= set(HYPERPARAMETERS[algo])
        assert set(defaults["policy_kwargs"]) <= set(POLICY_KWARGS[algo])
    base = copy.deepcopy(TrainConfig.default_config("sac"))
    assert TrainConfig(**base).validate().algo_kwargs() == DEFAULT_HYPERPARAMETERS["sac"]


def test_schema_keys_are_arguments_of_the_sb3_constructors_and_policies():
    sb3 = pytest.importorskip("stable_baselines3", reason="the train extra brings SB3")
    for algo in HYPERPARAMETERS:
        cls = getattr(sb3, algo.upper())
        policy = cls.policy_aliases["MlpPolicy"]
        assert set(HYPERPARAMETERS[algo]) <= set(inspect.signature(cls.__init__).parameters)
        assert set(POLICY_KWARGS[algo]) <= set(inspect.signature(policy.__init__).parameters)


def test_more_than_one_env_on_the_command_line_runs_in_subprocesses():
    from kinexplore.cli.train import vec_env_choice

    assert vec_env_choice(2, None) == AUTO and vec_env_choice(AUTO, None) == AUTO
    assert vec_env_choice(2, "dummy") == "dummy"
    assert vec_env_choice(1, None) is None and vec_env_choice(None, None) is None


def test_by_default_a_run_has_one_env_per_core_in_subprocesses():
    config = load_config(None, {})
    assert (config.n_envs, config.vec_env) == (AUTO, AUTO)
    assert load_config(None, {"n_envs": 1}).resolved().vec_env == "dummy"
    two = config.resolved(cores=2)
    assert (two.n_envs, two.vec_env) == (2, "subproc")
    one = config.resolved(cores=1)
    assert (one.n_envs, one.vec_env) == (1, "dummy")
    assert config.resolved().n_envs == cpu_count()
    native = load_config(None, {"vec_env": "native"}).resolved(cores=2)
    assert (native.n_envs, native.vec_env) == (2, "native")


@pytest.mark.parametrize("n_envs, n_steps", [(1, 2048), (2, 1024), (3, 683), (4, 512)])
def test_ppo_keeps_the_rollout_over_the_envs_unless_a_recipe_sets_n_steps(n_envs, n_steps):
    config = load_config(None, {"n_envs": n_envs}).resolved()
    assert config.hyperparameters["n_steps"] == n_steps  # stated in the saved config
    assert config.resolved() == config  # and trained again as it is
    assert load_config(None, {"n_envs": AUTO}).resolved(cores=n_envs).hyperparameters == \
        config.hyperparameters
    set_ = config_from_values({"hyperparameters": {"n_steps": 64}}, {"n_envs": n_envs})
    assert set_.resolved().hyperparameters["n_steps"] == 64  # per env: SB3's meaning
    assert "n_steps" not in load_config(None, {"algo": "sac", "n_envs": n_envs}).algo_kwargs()


@pytest.mark.parametrize("n_envs", [0, -1, "all", True, 1.5])
def test_n_envs_is_auto_or_a_positive_whole_number(n_envs):
    with pytest.raises(ConfigError, match="n_envs"):
        load_config(None, {"n_envs": n_envs})


def test_the_command_lines_n_envs_is_auto_or_a_positive_whole_number():
    import argparse

    from kinexplore.cli.train import env_count

    assert env_count("auto") == AUTO and env_count("3") == 3
    for text in ("0", "two", "-2"):
        with pytest.raises(argparse.ArgumentTypeError):
            env_count(text)


def test_every_registered_id_is_a_training_env_and_a_flat_one_trains_on_what_it_flattens():
    ids = [spec.id for spec in kinexplore_specs()]
    assert set(TIER_IDS) < set(ids) and "kinexplore/LinkageHardFlat-v1" in ids
    for env_id in ids:
        config = load_config(None, {"env": env_id})
        assert config.env == env_id
        assert config.dict_env == env_id.replace("Flat-", "-")


def test_an_unknown_id_is_refused_in_one_line_naming_every_id():
    with pytest.raises(ConfigError) as err:
        load_config(None, {"env": "kinexplore/LinkageHarder-v1"})
    message = str(err.value)
    assert "\n" not in message and message.startswith("unknown environment")
    assert all(spec.id in message for spec in kinexplore_specs())


def test_a_deprecated_id_is_refused_with_gymnasiums_message_naming_its_successor():
    with pytest.raises(ConfigError, match="deprecated. Please use `kinexplore/LinkageHard-v1`"):
        load_config(None, {"env": "kinexplore/LinkageHard-v0"})
