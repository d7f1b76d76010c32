"""Agents by name: every name takes the +shield suffix, and shielded rows say so."""

from __future__ import annotations

import pytest

from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.names import SHIELD_SUFFIX, agent_factory, is_shielded, resolve_agents
from kinexplore.agents.records import UserError
from kinexplore.agents.shield import ShieldedAgent, shielded_factory
from kinexplore.baselines.agents import SCRIPTED_AGENTS


@pytest.mark.parametrize("name", sorted(SCRIPTED_AGENTS))
def test_every_scripted_agent_takes_the_shield_suffix(name):
    plain, factory = agent_factory(name)
    assert plain == name and factory is SCRIPTED_AGENTS[name] and not is_shielded(factory)
    shielded, wrapped = agent_factory(name + SHIELD_SUFFIX)
    assert shielded == name + SHIELD_SUFFIX
    assert isinstance(wrapped, shielded_factory) and wrapped.factory is SCRIPTED_AGENTS[name]
    assert is_shielded(wrapped)


def test_shielded_episodes_and_rows_are_marked():
    agents = resolve_agents(["random", "random+shield"])
    assert list(agents) == ["random", "random+shield"]
    episodes, summary = evaluate(agents, ["kinexplore/Scissors-v0"], 1, seed=2,
                                 progress=False, max_steps=6)
    assert {(e.agent, e.shielded) for e in episodes} == {("random", False),
                                                          ("random+shield", True)}
    assert {(r["agent"], r["shielded"]) for r in summary["rows"]} == {
        ("random", False), ("random+shield", True)}


def test_a_shielded_factory_builds_shielded_agents():
    from kinexplore.identification.kinematics import DualArmRobot

    _, factory = agent_factory("info-seeking+shield")
    assert isinstance(factory(DualArmRobot(), seed=1), ShieldedAgent)


@pytest.mark.parametrize("name", ["nobody", "nobody+shield", "random+shield+shield",
                                  "ppo-linkage-unshielded"])
def test_an_unknown_name_is_refused_with_the_known_ones(name):
    with pytest.raises(UserError, match="random"):
        agent_factory(name)


def test_the_default_is_every_scripted_agent_as_it_is():
    assert resolve_agents(None) == dict(SCRIPTED_AGENTS)
