"""``kinexplore list`` names every registered id (flat ones too) with its tier and version, and
every agent ``evaluate`` takes by name with its kind."""

from __future__ import annotations

import json

import gymnasium as gym

from kinexplore.agents.evaluation.privileged import ORACLE_NAME
from kinexplore.agents.names import resolve_agents
from kinexplore.agents.pretrained import PRETRAINED
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.cli import main
from kinexplore.envs.registration import ENTRY_POINT, ENV_IDS, TIER_IDS


def listed(capsys) -> dict:
    assert main(["list", "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_every_registered_id_is_listed_with_its_tier_and_version(capsys):
    rows = {r["id"]: r for r in listed(capsys)["environments"]}
    registered = {i for i, spec in gym.registry.items() if spec.entry_point == ENTRY_POINT}
    assert set(rows) == registered
    for env_id, row in rows.items():
        assert row["version"] == gym.registry[env_id].version
        assert row["flat"] == bool(gym.registry[env_id].kwargs.get("flat"))
    assert {rows[i]["tier"] for i in ENV_IDS} == {"base"}
    assert [rows[i]["tier"] for i in TIER_IDS] == ["friction", "fragile", "hard", "ood"]
    for row in rows.values():
        if row["flat"]:  # a flat variant: the tier of the id it flattens
            assert rows[row["of"]]["tier"] == row["tier"] and not rows[row["of"]]["flat"]
        else:
            assert rows[row["flat_id"]]["of"] == row["id"]
    assert rows["kinexplore/LinkageHardFlat-v1"]["tier"] == "hard"


def test_every_agent_is_listed_with_its_kind_and_resolves_by_that_name(capsys):
    kinds = {a["name"]: a["kind"] for a in listed(capsys)["agents"]}
    assert kinds == {**dict.fromkeys(SCRIPTED_AGENTS, "scripted"),
                     **dict.fromkeys(PRETRAINED, "learned"), ORACLE_NAME: "privileged"}
    scripted = [n for n, k in kinds.items() if k != "learned"]  # no train extra needed
    assert set(resolve_agents(scripted)) == set(scripted)


def test_the_text_lists_the_same_names_in_aligned_columns(capsys):
    data = listed(capsys)
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    for row in data["environments"]:
        assert row["id"] in text
    lines = [line for line in text.splitlines() if line.startswith("kinexplore/")]
    tiers = {line.index(row["tier"] + " ") for line, row in zip(lines, data["environments"],
                                                                strict=True)}
    assert len(tiers) == 1  # one tier column, whatever the id's length
    for agent in data["agents"]:
        assert any(line.split() == [agent["name"], agent["kind"]] for line in text.splitlines())
