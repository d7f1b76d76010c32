"""The shipped policy: it loads by name, plays an episode, and its config trains again."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kinexplore.agents import pretrained
from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.optional import MissingTrainExtra
from kinexplore.agents.pretrained import (
    PRETRAINED,
    SHIPPED,
    pretrained_agent_factory,
    pretrained_path,
)
from kinexplore.agents.training.train_config import load_config
from kinexplore.cli import main

SHORT = {"max_episode_steps": 40}
DATA = Path(__file__).resolve().parent / "data"


def test_every_shipped_policy_is_package_data_with_its_config_and_provenance():
    assert set(PRETRAINED.values()) == set(SHIPPED)
    for name in SHIPPED:
        folder = pretrained_path(name).parent
        assert (folder / "config.json").is_file()
        record = pretrained.provenance(name)
        assert {"commit", "training_seed", "command"} <= set(record)
        assert pretrained_path(name).stat().st_size <= 5 * 2**20  # at most 5 MB


@pytest.mark.slow
def test_the_shipped_policy_reproduces_its_recorded_episodes():
    """The policy alone on six development seeds plays exactly the recorded episodes: the same
    steps, identification step, outcome and structure (an untrained or different model, or a
    changed observation, plays others)."""
    pytest.importorskip("stable_baselines3")
    record = json.loads((DATA / "ppo_linkage_episodes.json").read_text())
    episodes, _ = evaluate({record["agent"]: pretrained_agent_factory(record["agent"])},
                           record["envs"], record["episodes_per_env"], seed=record["first_seed"],
                           progress=False)
    played = [{"env": e.env, "seed": e.seed, "steps": e.steps,
               "identified_step": e.identified_step, "success": e.success,
               "damaged": e.damaged, "found_structure": e.found_structure,
               "true_structure": e.true_structure} for e in episodes]
    assert played == record["episodes"]


def test_evaluate_scores_the_shipped_policy_by_name_with_and_without_the_shield(capsys):
    pytest.importorskip("stable_baselines3")
    assert main(["evaluate", "--agent", "ppo-linkage", "--agent", "ppo-linkage+shield",
                 "--env", "kinexplore/Scissors-v0", "--episodes", "1",
                 "--env-kwargs", json.dumps(SHORT), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {(e["agent"], e["shielded"]) for e in out["episodes"]} == {
        ("ppo-linkage", False), ("ppo-linkage+shield", True)}
    assert {(r["agent"], r["shielded"]) for r in out["summary"]["rows"]} == {
        ("ppo-linkage", False), ("ppo-linkage+shield", True)}
    assert not pretrained_agent_factory("ppo-linkage").shielded  # the policy alone
    assert pretrained_agent_factory("ppo-linkage", shielded=True).shielded


def test_an_unknown_name_lists_the_shipped_policies(capsys):
    assert main(["evaluate", "--agent", "ppo-nothing", "--episodes", "1"]) == 2
    assert "ppo-linkage" in capsys.readouterr().err


def test_without_the_train_extra_the_error_names_it(monkeypatch, capsys):
    def missing() -> None:
        raise MissingTrainExtra("learned agents need the train extra")

    monkeypatch.setattr("kinexplore.agents.policies.require_sb3", missing)
    assert main(["evaluate", "--agent", "ppo-linkage", "--episodes", "1"]) == 2
    assert "train extra" in capsys.readouterr().err


def test_the_shipped_config_reads_as_a_recipe():
    config = load_config(pretrained_path("ppo-linkage").parent / "config.json", {})
    assert config.env == "kinexplore/Linkage-v0"
    assert config.algo == pretrained.provenance("ppo-linkage")["algo"]


@pytest.mark.slow
def test_training_from_the_shipped_config_runs(tmp_path):
    pytest.importorskip("stable_baselines3")
    config = pretrained_path("ppo-linkage").parent / "config.json"
    assert main(["train", "--config", str(config), "--timesteps", "256", "--out",
                 str(tmp_path / "run")]) == 0
    assert (tmp_path / "run" / "model.zip").is_file()
