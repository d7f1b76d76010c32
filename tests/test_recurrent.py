"""A policy with memory is scored with it: the harness threads ``predict``'s state and
``episode_start`` through an episode as SB3's ``evaluate_policy`` does, in its own process, in
an agent's and behind the shield, and refuses a policy class it could not play faithfully."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from isolation_agents import Remembering

from kinexplore.agents.evaluation.harness import run_episode
from kinexplore.agents.evaluation.isolated import isolated_factory, stop_children
from kinexplore.agents.names import agent_factory
from kinexplore.agents.shield import shielded_factory

LINKAGE = "kinexplore/Linkage-v0"
STEPS = 12
"""Steps of each compared episode (none identifies the object this soon)."""
SEED = 7


@pytest.fixture(autouse=True)
def no_children_left():
    yield
    stop_children()


def test_the_harness_hands_each_step_the_state_the_step_before_returned():
    spec = "isolation_agents:Remembering"
    label, isolated = agent_factory(spec)  # an entry point plays in its own process
    assert isinstance(isolated, isolated_factory)
    for factory in (Remembering, isolated, shielded_factory(Remembering)):
        for seed in (0, 1):  # a kept child starts its next episode afresh
            assert run_episode(factory, label, LINKAGE, seed, max_steps=4).steps == 4


class Recording:
    """A factory whose agents' actions are kept, in order (``actions``)."""

    def __init__(self, factory: Any) -> None:
        self.factory = factory
        self.actions: list[dict[str, np.ndarray]] = []

    def __call__(self, robot: Any, **public: Any) -> Any:
        agent = self.factory(robot, **public)
        predict = agent.predict

        def recorded(*args: Any, **kwargs: Any) -> Any:
            action, state = predict(*args, **kwargs)
            self.actions.append({k: np.array(v) for k, v in action.items()})
            return action, state

        agent.predict = recorded
        return agent


@pytest.fixture(scope="module")
def recurrent(tmp_path_factory) -> tuple[Any, Path]:
    """An untrained sb3-contrib RecurrentPPO (its random LSTM is all the memory the test needs)
    saved by SB3 alone, so scored on make_training_env's defaults."""
    pytest.importorskip("sb3_contrib")
    from sb3_contrib import RecurrentPPO

    from kinexplore.agents.training.train_env import make_training_env

    model = RecurrentPPO("MlpLstmPolicy", make_training_env(LINKAGE), n_steps=16,
                         batch_size=16, seed=0, device="cpu",
                         policy_kwargs={"lstm_hidden_size": 16, "net_arch": [16]})
    path = tmp_path_factory.mktemp("recurrent") / "model.zip"
    model.save(path)
    return model, path


def rollout(model: Any, shield: bool, stateful: bool = True) -> tuple[np.ndarray, list[float]]:
    """The model's own episode of :data:`SEED` on its training env: its actions and the
    interaction forces; ``stateful`` as ``evaluate_policy`` plays it, else with its memory
    dropped at every step (the harness's old call)."""
    from kinexplore.agents.training.train_env import RewardShaping, make_training_env

    env = make_training_env(LINKAGE, {"max_episode_steps": STEPS},
                            shaping=RewardShaping(shield=shield))
    obs, _ = env.reset(seed=SEED)
    state, start, actions, forces = None, True, [], []
    done = False
    while not done:
        action, state = model.predict(obs, state=state if stateful else None,
                                      episode_start=np.array([start]), deterministic=True)
        start = False
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        forces.append(float(info["interaction_force"]))
        done = terminated or truncated
    return np.array(actions), forces


@pytest.mark.parametrize("shield, allow_pickle", [(False, False), (True, False), (False, True)])
def test_a_recurrent_policy_is_scored_as_its_own_stateful_rollout(recurrent, shield,
                                                                  allow_pickle):
    from kinexplore.agents.policies import box_to_dict, learned_agent_factory
    from kinexplore.agents.weights import UnsafePickleWarning, WeightsOnlyModel

    model, path = recurrent
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnsafePickleWarning)  # the opt-in, asked for
        factory = Recording(learned_agent_factory(path, shielded=shield,
                                                  allow_pickle=allow_pickle))
    assert isinstance(factory.factory.model(), WeightsOnlyModel) != allow_pickle
    episode = run_episode(factory, "lstm", LINKAGE, SEED, {"max_episode_steps": STEPS})
    actions, forces = rollout(model, shield)
    assert episode.steps == STEPS == len(actions)
    np.testing.assert_allclose(episode.force_trace, forces, rtol=0, atol=1e-9)
    if not shield:  # behind the shield the harness sees the shielded actions
        for played, own in zip(factory.actions, map(box_to_dict, actions), strict=True):
            np.testing.assert_array_equal(played["pas"], own["pas"])
            np.testing.assert_allclose(played["move"], own["move"], atol=1e-6)
    stateless, stateless_forces = rollout(model, shield, stateful=False)
    assert np.abs(stateless[1:] - actions[1:]).max() > 1e-3  # its memory changes its actions
    assert not np.allclose(stateless_forces, forces, rtol=0, atol=1e-9)  # and the episode


@pytest.mark.slow
def test_a_recurrent_policy_in_its_own_process_is_scored_as_in_this_one(recurrent):
    """The child threads the state: its episode is the in-process one, the stateful rollout."""
    model, path = recurrent
    label, isolated = agent_factory(str(path))  # a model file plays in its own process
    assert isinstance(isolated, isolated_factory)
    there = run_episode(isolated, label, LINKAGE, SEED, {"max_episode_steps": STEPS})
    np.testing.assert_allclose(there.force_trace, rollout(model, shield=False)[1], rtol=0,
                               atol=1e-9)


def test_a_policy_class_the_harness_cannot_vouch_for_is_refused_in_one_line(tmp_path, capsys):
    """sb3-contrib's TQC: a policy the harness was never shown to play as it was trained is
    refused, read weights-only or unpickled, before any episode (and before any unpickling)."""
    pytest.importorskip("sb3_contrib")
    from sb3_contrib import TQC

    from kinexplore.agents.training.train_env import make_training_env
    from kinexplore.agents.weights import ALLOW_PICKLE_OPTION, ModelFileError, check_policy_class
    from kinexplore.cli import main

    path = tmp_path / "tqc" / "model.zip"
    path.parent.mkdir()
    TQC("MlpPolicy", make_training_env(LINKAGE), buffer_size=100, seed=0,
        device="cpu").save(path)
    for opt_in in ([], [ALLOW_PICKLE_OPTION]):
        assert main(["evaluate", "--agent", str(path), "--env", LINKAGE, "--episodes", "1",
                     *opt_in]) == 2
        (line,) = capsys.readouterr().err.strip().splitlines()
        assert (f"{path}: its policy class sb3_contrib.tqc.policies.TQCPolicy is not one the "
                "harness is known to play faithfully (") in line
        assert "sb3_contrib.common.recurrent.policies.RecurrentActorCriticPolicy" in line
    with pytest.raises(ModelFileError, match="builtins.object is not one"):
        check_policy_class(path, object())  # an unpickled model's policy, checked again
