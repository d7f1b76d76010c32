"""The information-seeking explorer: compliant excitation, partitions chosen by observed gain."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import kinexplore.envs  # noqa: F401  (registers the ids)
from kinexplore.agents.evaluation.harness import make_agent, play_episode
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.base import ObservedBelief
from kinexplore.baselines.info_seeking import (
    DWELL,
    PARTITIONS,
    REVISIT,
    CompliantExplorer,
    PartitionChooser,
    information,
)
from kinexplore.envs.robot import default_robot


def _belief(structure: str, probability: float, std: dict[str, float]) -> ObservedBelief:
    return ObservedBelief(structure, probability, {n: 0.0 for n in std}, std)


def test_information_is_the_worst_constants_precision_once_the_structure_holds():
    settled = _belief("R", 0.999, {"a0": 2e-3, "a1": 1e-3, "theta0": 1e-3, "theta2": 1e-3})
    structure, precision = information(settled)
    assert structure == "R" and precision == pytest.approx((2e-3 / 1e-3) ** -2)
    assert information(_belief("R", 0.9, settled.std)) == (None, 0.0)
    assert information(None) == (None, 0.0)
    done = _belief("R", 0.999, {"a0": 0.0, "a1": 0.0, "theta0": 0.0, "theta2": 0.0})
    assert information(done)[1] == math.inf


def test_the_partition_that_brought_most_information_leads():
    """Each partition is measured once; the one whose dwell raised the worst precision most is
    chosen next (the case whose best move is known), and a stale one is measured again."""
    chooser = PartitionChooser(len(PARTITIONS))
    gains = [1.0, 5.0, 2.0, 0.5]  # precision gained per dwell by each partition
    precision = 1.0
    current = chooser.begin(("RR", precision))
    for _ in PARTITIONS:  # every partition takes its turn while the structure holds
        precision += gains[current]
        current = chooser.end(("RR", precision))
        chooser.begin(("RR", precision))
    assert chooser.rates == pytest.approx([g / DWELL for g in gains])
    assert current == 1
    for _ in range(REVISIT):  # the best leads until the others' measurements go stale
        precision += gains[current]
        current = chooser.end(("RR", precision))
        chooser.begin(("RR", precision))
    assert current != 1


def test_partitions_take_turns_while_the_structure_is_uncertain():
    chooser = PartitionChooser(len(PARTITIONS))
    chooser.begin((None, 0.0))
    order = [chooser.end((None, 0.0)) for _ in range(len(PARTITIONS))]
    assert order == [1, 2, 3, 0] and all(r is None for r in chooser.rates)


def test_one_joint_leads_and_the_others_comply():
    explorer = CompliantExplorer(default_robot())
    obs = {"joint_effort": np.zeros(4), "joint_pos": np.zeros(4), "joint_vel": np.zeros(4)}
    for _ in range(3 * DWELL):
        action = explorer.act(obs, None)
        assert action["pas"].sum() == 1
        assert np.count_nonzero(action["move"]) <= 1


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["kinexplore/Scissors-v0", "kinexplore/Glasses-v0",
                                    "kinexplore/Linkage-v0"])
def test_info_seeking_identifies_safely(env_id):
    env = gym.make(env_id)
    try:
        agent = make_agent(SCRIPTED_AGENTS["info-seeking"], env, 5)
        ep = play_episode(env, agent, "info-seeking", env_id, 5)
    finally:
        env.close()
    assert ep.success and not ep.damaged and not ep.false_identification
    assert agent.found_mobility() == ep.true_mobility
