"""The summary's paired comparisons: every agent against its reference agent only, and only
from enough shared seeds for the sign test to separate two agents."""

from __future__ import annotations

from kinexplore.agents.evaluation.episode import Episode
from kinexplore.agents.evaluation.summary import (
    MIN_PAIRED_SEEDS,
    format_table,
    paired,
    reference_agent,
    sign_test,
    summarize,
)

ENV = "kinexplore/Scissors-v0"


def episode(agent: str, seed: int, steps: int | None, env: str = ENV) -> Episode:
    """An episode that succeeded at ``steps`` (None: failed at the 500-step budget)."""
    return Episode(env=env, agent=agent, seed=seed, true_structure="R", found_structure="R",
                   structure_probability=1.0, true_mobility=2, found_mobility=2,
                   identified_step=steps, success=steps is not None,
                   false_identification=False, damaged=False, param_errors={}, param_std={},
                   worst_length_error=0.0, worst_angle_error=0.0, steps=steps or 500,
                   budget=500, steps_to_tolerance=steps, peak_force=1.0, peak_torque=0.1,
                   peak_drift=0.0, physics_failure="", wall_time=0.1)


def runs(agent: str, n: int, steps: int | None, env: str = ENV) -> list[Episode]:
    return [episode(agent, seed, steps, env) for seed in range(n)]


def test_the_reference_is_random_and_random_behind_the_shield_for_shielded_agents():
    assert reference_agent("info-seeking") == "random"
    assert reference_agent("ppo-linkage") == "random"
    assert reference_agent("info-seeking+shield") == "random+shield"


def test_each_agent_is_paired_with_its_reference_alone():
    n = MIN_PAIRED_SEEDS
    episodes = (runs("random", n, 40) + runs("info-seeking", n, 20) + runs("paper-line", n, None)
                + runs("random+shield", n, 30) + runs("info-seeking+shield", n, 25))
    rows = {(r["agent"], r["versus"]): r for r in paired(episodes)}
    assert set(rows) == {("info-seeking", "random"), ("paper-line", "random"),
                         ("info-seeking+shield", "random+shield")}
    assert (rows["info-seeking", "random"]["wins"], rows["info-seeking", "random"]["losses"]) \
        == (n, 0)
    assert rows["paper-line", "random"]["losses"] == n  # a failure counts as the budget
    assert rows["info-seeking+shield", "random+shield"]["wins"] == n
    assert rows["info-seeking", "random"]["sign_test_p"] == sign_test(n, 0) < 1e-5


def test_fewer_shared_seeds_than_the_minimum_give_no_row_and_the_table_says_so():
    few = MIN_PAIRED_SEEDS - 1
    episodes = runs("random", few, 40) + runs("info-seeking", few, 20)
    assert paired(episodes) == []
    summary = summarize(episodes)
    assert summary["paired"] == []
    assert f"need {MIN_PAIRED_SEEDS} episodes" in format_table(summary)
    # seeds played by one agent only do not count
    other_seeds = [episode("info-seeking", s, 20) for s in range(few, few + 5)]
    assert paired(episodes + runs("random", 0, 40) + other_seeds) == []
    last = [episode("random", few, 40), episode("info-seeking", few, 20)]
    assert len(paired(episodes + last)) == 1


def test_without_the_reference_agent_nothing_is_paired():
    n = MIN_PAIRED_SEEDS
    assert paired(runs("info-seeking", n, 20) + runs("paper-line", n, 90)) == []
    # the reference is looked up per environment
    other = "kinexplore/Glasses-v0"
    assert paired(runs("info-seeking", n, 20) + runs("random", n, 30, env=other)) == []


def test_the_table_gives_one_episode_in_two_hundred_and_a_half_step_median():
    """1 failure in 200 is 99.5 %, not a rounded 100 %; a median between two episodes' steps
    is printed as it is; a long tier id keeps its columns aligned."""
    env = "kinexplore/LinkageFriction-v1"
    episodes = runs("random", 199, 40, env) + [episode("random", 199, None, env)]
    episodes += [episode("info-seeking", s, 20 + s % 2, env) for s in range(200)]
    lines = format_table(summarize(episodes)).splitlines()
    rows = {line.split()[0]: line for line in lines[2:4]}
    assert "99.5% [" in rows["random"] and "100.0% [" in rows["info-seeking"]
    assert " 20.5 [" in rows["info-seeking"]
    assert len({len(line) for line in lines[:4]}) == 1


LONG_NAME = "kinexplore-LinkageHard-v1"
"""An agent name as rl-zoo3 names a model: longer than the table's usual agent column."""


def column_starts(line: str, cells: list[str]) -> list[int]:
    """Where each of ``cells`` starts in ``line``, searched left to right."""
    starts, at = [], 0
    for cell in cells:
        at = line.index(cell, at)
        starts.append(at)
        at += len(cell)
    return starts


def test_a_long_agent_name_widens_its_column_and_keeps_the_others_aligned():
    long_env = "kinexplore/LinkageFrictionFlat-v1"
    episodes = (runs(LONG_NAME, MIN_PAIRED_SEEDS, 30, long_env)
                + runs("random", MIN_PAIRED_SEEDS, 40, long_env)
                + runs("random", MIN_PAIRED_SEEDS, 40))
    lines = format_table(summarize(episodes)).splitlines()
    head, rows = lines[0], lines[2:5]
    env_at, n_at = head.index("env"), head.index("  n") + 2
    for row in rows:
        agent, env, n = row.split()[:3]
        assert column_starts(row, [agent, env]) == [0, env_at]
        assert row.index(f" {n} ", env_at + len(env)) + 1 + len(n) == n_at + 1  # right-aligned
    pair_head = next(k for k, line in enumerate(lines) if line.startswith("paired"))
    pair_lines = lines[pair_head:pair_head + 2]
    seeds_end = [line.index("seeds") + len("seeds") for line in pair_lines[:1]]
    row_end = pair_lines[1].index(f" {MIN_PAIRED_SEEDS} ") + 1 + len(str(MIN_PAIRED_SEEDS))
    assert seeds_end == [row_end]


def test_the_gap_table_fits_long_names():
    from kinexplore.agents.evaluation.gap import Gap, format_gaps

    rows = [Gap("kinexplore/LinkageFrictionFlat-v1", LONG_NAME, "R", 5, 30.0, 20.0, 1.5,
                (1.2, 1.8)),
            Gap(ENV, "random", "R", 0, float("nan"), float("nan"), float("nan"),
                (float("nan"), float("nan")))]
    head, *lines = format_gaps(rows).splitlines()
    for line, row in zip(lines, rows, strict=True):
        assert column_starts(line, [row.agent, row.env.split("/")[-1], row.structure]) == [
            0, head.index("env"), head.index("structure")]
