"""The mobility search of section 3.2: right with and without outside pushes, the paper's own
partition, every partition available, and never a damaged object."""

from __future__ import annotations

from math import comb

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.baselines.mobility import (
    MobilitySearch,
    PushRecord,
    _verdict_of_pushes,
    _verdict_of_set,
    partitions,
)
from kinexplore.envs.linkage_env import linkage_env_of
from kinexplore.envs.sensors import Disturbance
from kinexplore.identification.kinematics import Actuation

TORQUE_PER_FORCE = Disturbance().torque / Disturbance().force
"""N m per N: the default disturbance's torque-to-force ratio."""


def search_episode(env_id: str, seed: int, force: float):
    """Run the search alone until it decides; its result, primary set, steps and whether any
    step damaged the object (the env's info, every step)."""
    env = gym.make(env_id, disturbance={"force": force, "torque": TORQUE_PER_FORCE * force},
                   terminate_on_identified=False)
    try:
        obs, _ = env.reset(seed=seed)
        search = MobilitySearch(linkage_env_of(env).robot.actuation)
        steps, damaged = 0, False
        while (action := search.act(obs)) is not None:
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            damaged |= bool(info["damaged"])
            assert not (terminated or truncated), info
        return search, steps, damaged, linkage_env_of(env)._truth().p + 1
    finally:
        env.close()


@pytest.mark.parametrize("force", [0.0, 1.0])
@pytest.mark.parametrize(("env_id", "mobility"), [("kinexplore/Scissors-v0", 2),
                                                  ("kinexplore/Glasses-v0", 3)])
def test_the_search_finds_the_mobility_with_and_without_outside_pushes(env_id, mobility,
                                                                        force):
    for seed in (0, 1):
        search, steps, damaged, true_mobility = search_episode(env_id, seed, force)
        assert true_mobility == mobility
        assert search.result == mobility, [r.verdict for r in search.records]
        assert search.pas is not None and len(search.pas) == mobility
        assert not damaged
        assert steps < 500


def test_the_search_accepts_the_paper_example_2_partition_on_glasses():
    """Arm 1 plus arm 2's shoulder (joints 0, 1, 2): the set Example 2 explores with."""
    search, _, damaged, _ = search_episode("kinexplore/Glasses-v0", 0, 0.0)
    assert search.result == 3 and search.pas == (0, 1, 2) and not damaged


def test_the_search_finds_a_rigid_object_and_a_slider_without_pushes():
    """Linkage-v0 seed 11 is rigid (m = 1) and seed 1 a single slider (m = 2)."""
    for seed, mobility in ((11, 1), (1, 2)):
        search, _, damaged, true_mobility = search_episode("kinexplore/Linkage-v0", seed, 0.0)
        assert true_mobility == mobility
        assert search.result == mobility and not damaged


def test_every_partition_of_each_size_is_available_in_the_documented_order():
    for m in range(1, 5):
        sets = partitions(m)
        assert len(sets) == len(set(sets)) == comb(4, m)
        assert all(len(s) == m and list(s) == sorted(s) for s in sets)
    assert partitions(2)[0] == (0, 1)  # arm 1: Example 1
    assert partitions(3)[0] == (0, 1, 2)  # arm 1 plus arm 2's shoulder: Example 2
    with pytest.raises(ValueError, match="1 to 4"):
        partitions(0)


def _record(verdict: str, quiet: bool = True) -> PushRecord:
    return PushRecord(1, (0,), 1, 1.0, 0.04, 1.0, 5.0, 1.0, 0.5, quiet, verdict)


def test_one_yield_makes_a_set_loose_and_only_blocks_everywhere_fix_the_chain():
    assert _verdict_of_set(["over", "under"]) == "under"
    assert _verdict_of_set(["over", "over", "over"]) == "over"
    assert _verdict_of_set(["over", "unclear"]) == "unclear"
    assert _verdict_of_set([]) == "unclear"


def test_a_joint_is_blocked_only_both_ways_and_yields_unless_blocked():
    assert _verdict_of_pushes([_record("under")]) == "under"
    assert _verdict_of_pushes([_record("unclear", False), _record("under", False)]) == "under"
    # one blocked way is an object's joint limit, not a fixed chain
    assert _verdict_of_pushes([_record("over")]) == "unclear"
    assert _verdict_of_pushes([_record("over"), _record("unclear")]) == "unclear"
    assert _verdict_of_pushes([_record("over"), _record("over")]) == "over"
    assert _verdict_of_pushes([_record("under", False), _record("over", False)]) == "unclear"


def test_a_chain_that_never_moves_is_not_called_loose():
    """Fed a chain whose pushed joint never moves and whose efforts never change, no push may
    pass for a yield: the search never grows the primary set past one joint."""
    search = MobilitySearch(Actuation())
    still = {"joint_pos": np.zeros(4), "joint_vel": np.zeros(4), "joint_effort": np.zeros(4)}
    for _ in range(2000):
        if search.act(still) is None:
            break
    assert search.done and search.result == 1
    assert all(r.verdict != "under" for r in search.records)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="push_amplitude"):
        MobilitySearch(Actuation(), push_amplitude=0.0)
    with pytest.raises(ValueError, match="yield_stiffness"):
        MobilitySearch(Actuation(), yield_stiffness=50.0, block_stiffness=40.0)
