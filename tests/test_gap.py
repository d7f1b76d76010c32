"""The gap to the limit: an agent's median steps over the oracle's on the seeds both solve."""

from __future__ import annotations

import math

import pytest

from kinexplore.agents.evaluation.episode import Episode
from kinexplore.agents.evaluation.gap import ALL_STRUCTURES, format_gaps, gap_to_limit

ENV = "kinexplore/Linkage-v0"


def episode(agent: str, seed: int, structure: str, steps: int | None) -> Episode:
    """A scored episode: a success at ``steps``, or a failure at the budget (None)."""
    return Episode(
        env=ENV, agent=agent, seed=seed, true_structure=structure, found_structure=structure,
        structure_probability=1.0, true_mobility=1, found_mobility=None,
        identified_step=steps, success=steps is not None, false_identification=False,
        damaged=False, param_errors={}, param_std={}, worst_length_error=None,
        worst_angle_error=None, steps=steps or 500, budget=500, steps_to_tolerance=None,
        peak_force=0.0, peak_torque=0.0, peak_drift=0.0, physics_failure="", wall_time=0.0)


def test_the_gap_is_the_ratio_of_medians_on_the_seeds_both_solve():
    episodes = [episode("oracle", s, "R", 10) for s in range(20)]
    episodes += [episode("oracle", s, "RR", 40) for s in range(20, 30)]
    # the agent needs 3x the oracle's steps on R and 1.5x on RR, and fails seeds 0-4, which
    # must not count (a failure says nothing about speed)
    episodes += [episode("agent", s, "R", None if s < 5 else 30) for s in range(20)]
    episodes += [episode("agent", s, "RR", 60) for s in range(20, 30)]
    # a seed the oracle fails is left out too
    episodes += [episode("oracle", 30, "R", None), episode("agent", 30, "R", 1)]
    rows = {g.structure: g for g in gap_to_limit(episodes)}
    assert set(rows) == {"R", "RR", ALL_STRUCTURES}
    assert rows["R"].seeds == 15 and rows["R"].ratio == pytest.approx(3.0)
    assert rows["RR"].seeds == 10 and rows["RR"].ratio == pytest.approx(1.5)
    assert rows["R"].interval == pytest.approx((3.0, 3.0))  # constant steps: no spread
    assert rows[ALL_STRUCTURES].seeds == 25
    assert rows[ALL_STRUCTURES].ratio == pytest.approx(30.0 / 10.0)  # medians of the pooled seeds
    assert "3.00x" in format_gaps(list(rows.values()))


def test_the_interval_covers_the_ratio_and_is_reproducible():
    episodes = []
    for s in range(60):
        episodes.append(episode("oracle", s, "R", 10 + s % 7))
        episodes.append(episode("agent", s, "R", 20 + (3 * s) % 11))
    first = gap_to_limit(episodes, seed=1)[0]
    assert first.interval[0] < first.ratio < first.interval[1]
    assert gap_to_limit(episodes, seed=1)[0] == first


def test_no_shared_seed_gives_no_ratio_and_no_limit_is_an_error():
    rows = gap_to_limit([episode("oracle", 0, "R", None), episode("agent", 0, "R", 12)])
    assert rows[-1].seeds == 0 and math.isnan(rows[-1].ratio)
    with pytest.raises(ValueError, match="no episode of the limit agent"):
        gap_to_limit([episode("agent", 0, "R", 12)])
