"""The isolated runner: an agent the package does not ship plays from its own process and
finds nothing of the environment there; an in-process agent gets a copy of each observation;
the isolated episodes are the in-process ones; an agent that raises, dies or hangs fails its
episode with a clear message, and the harness does not wait on it."""

from __future__ import annotations

import json
import os
import time

import pytest
from isolation_agents import OUT, Snoop, module_globals_hidden

from kinexplore.agents.evaluation.harness import run_episode
from kinexplore.agents.evaluation.isolated import (
    IsolatedAgentError,
    isolated_factory,
    stop_children,
)
from kinexplore.agents.names import agent_factory, factory_in_process
from kinexplore.cli import main

COMPARED = ("steps", "identified_step", "success", "false_identification", "damaged",
            "found_structure", "found_mobility", "physics_failure", "param_errors",
            "peak_force", "shielded", "privileged")
"""What an episode's outcome is made of (not its wall time)."""


@pytest.fixture(autouse=True)
def no_children_left():
    yield
    stop_children()


@pytest.fixture
def snoop_file(tmp_path, monkeypatch):
    path = tmp_path / "snoop.jsonl"
    monkeypatch.setenv(OUT, str(path))
    return path


def findings(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_an_isolated_agent_finds_nothing_of_the_environment(snoop_file):
    label, factory = agent_factory("isolation_agents:Snoop")
    assert label == "Snoop" and getattr(factory, "isolated", False)
    for seed in (0, 1):  # the second episode reuses the child
        episode = run_episode(factory, label, "kinexplore/Linkage-v0", seed, max_steps=4)
        assert episode.steps == 4
    found = findings(snoop_file)
    assert len(found) == 8
    assert {f["pid"] for f in found} != {os.getpid()}  # it ran elsewhere
    assert all(f["referrers"] == [] and f["globals"] == [] and f["objects"] == []
               for f in found), found


def test_an_in_process_agent_gets_a_copy_whose_referrers_reach_nothing(snoop_file):
    run_episode(Snoop, "snoop", "kinexplore/Linkage-v0", 3, max_steps=4)
    found = findings(snoop_file)
    assert len(found) == 4 and {f["pid"] for f in found} == {os.getpid()}
    assert all(f["referrers"] == [] and f["globals"] == [] for f in found), found
    # the walk can see the environment where it is: in this process's objects
    assert all("LinkageEnv" in f["objects"] for f in found)


def test_the_module_walk_would_see_a_global_holding_the_environment(monkeypatch):
    import gymnasium as gym

    from kinexplore.agents.evaluation import harness

    env = gym.make("kinexplore/Scissors-v0")
    monkeypatch.setattr(harness, "_LEAK", env.unwrapped, raising=False)
    assert "LinkageEnv" in module_globals_hidden()


@pytest.mark.parametrize("name", ["random", "info-seeking"])
@pytest.mark.parametrize("env_id,seeds", [("kinexplore/Scissors-v0", (0, 1)),
                                          ("kinexplore/Linkage-v0", (2, 5))])
def test_isolated_episodes_equal_in_process_ones(name, env_id, seeds):
    label, here = agent_factory(name)
    there = isolated_factory(name, factory_in_process, label=label)
    for seed in seeds:
        a = run_episode(here, label, env_id, seed).public()
        b = run_episode(there, label, env_id, seed).public()
        assert {k: a[k] for k in COMPARED} == {k: b[k] for k in COMPARED}, (env_id, seed)


def test_a_shielded_isolated_agent_is_recorded_as_shielded():
    label, factory = agent_factory("isolation_agents:Snoop+shield")
    assert label == "Snoop+shield"
    os.environ.setdefault(OUT, os.devnull)
    episode = run_episode(factory, label, "kinexplore/Scissors-v0", 0, max_steps=2)
    assert episode.shielded


def play(name: str, timeout: float | None = None) -> tuple[str, float]:
    label, factory = agent_factory(f"isolation_agents:{name}")
    if timeout is not None:
        factory = isolated_factory(f"isolation_agents:{name}", factory_in_process, label=label,
                                   timeout=timeout)
    t0 = time.monotonic()
    with pytest.raises(IsolatedAgentError) as err:
        run_episode(factory, label, "kinexplore/Scissors-v0", 0, max_steps=10)
    return str(err.value), time.monotonic() - t0


def test_an_agent_that_raises_fails_its_episode_naming_the_step_and_the_error():
    message, _ = play("Raising")
    assert "'Raising' at step 3 raised ValueError: the agent's own bug" in message
    assert "isolation_agents.py" in message


def test_an_agent_whose_process_dies_fails_its_episode():
    message, _ = play("Dying")
    assert "'Dying' at step 2: its process died (exit code 3)" in message


def test_an_agent_that_hangs_is_stopped_at_its_timeout():
    message, elapsed = play("Hanging", timeout=2.0)
    assert "'Hanging' at step 1: no answer in 2 s (stopped)" in message
    assert elapsed < 30.0  # the start-up plus the timeout, not the agent's hour


def test_a_bad_entry_point_fails_with_one_line(capsys):
    for spec, expected in (("isolation_agents:Nothing", "cannot be loaded"),
                           ("isolation_agents:not_a_factory", "TypeError")):
        code = main(["evaluate", "--agent", spec, "--env", "kinexplore/Scissors-v0",
                     "--episodes", "1", "--no-progress"])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and expected in err, err


def test_a_forged_answer_is_never_unpickled(snoop_file):
    message, _ = play("Forging")
    assert "'Forging' at step 1: an answer that is not one" in message
    assert not snoop_file.exists()


def test_an_answer_too_long_is_refused_unread():
    message, _ = play("Flooding")
    assert "'Flooding' at step 1: an answer longer than 65536 bytes (stopped)" in message


def test_arrays_cross_the_pipe_exactly_and_nothing_else_is_decoded():
    import numpy as np

    from kinexplore.agents.evaluation.wire import pack, unpack

    action = {"pas": np.array([1, 0, 1, 1], dtype=np.int8),
              "move": np.array([0.1, -1.0, 1e-7, 0.3], dtype=np.float32)}
    layout, data = pack(action)
    back = unpack(json.loads(json.dumps(layout)), data)  # the head travels as JSON
    assert all(back[k].dtype == v.dtype and np.array_equal(back[k], v) for k, v in action.items())
    back["move"][0] = 5.0  # a fresh, writable copy
    for bad_layout, bad_data in ((layout, data + b"\0"), ([["x", "|O", [1]]], b"\0" * 8),
                                 ([["x", "<f4", [-1]]], data)):
        with pytest.raises(ValueError):
            unpack(bad_layout, bad_data)


def test_the_recorded_overhead_is_within_the_goal():
    """benchmarks/results/isolation.json: the same episodes in-process and isolated, in one
    run, with equal outcomes and the isolated runner's cost within issue 33's goal."""
    from pathlib import Path

    record = json.loads((Path(__file__).resolve().parents[1] / "benchmarks" / "results"
                         / "isolation.json").read_text())
    assert record["mismatches"] == []
    assert sum(r["episodes"] for r in record["rows"]) >= 40
    assert record["overhead"] <= record["goal"] == 0.20
