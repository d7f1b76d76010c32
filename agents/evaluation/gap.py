"""The gap to the limit: how many times the privileged oracle's steps an agent needs.

For one environment, one structure and one agent, the gap is the agent's median steps to
success over the oracle's, on the seeds both solve (a seed only one of them solves says
nothing about speed; it counts in the success rates instead).  Its interval is a paired
percentile bootstrap over those seeds: the seeds are resampled together, so the two medians
move with the linkages they were measured on.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .episode import Episode
from .summary import AGENT_WIDTH, CONFIDENCE, column_width, short_env

GAP_ENV_WIDTH = 20
"""Fewest characters of the gap table's environment column (its layout in the records)."""

ORACLE = "oracle"
"""The name of the limit every gap is measured against."""

BOOTSTRAP_RESAMPLES = 2000
"""Resamples of the paired bootstrap: the interval's ends move by about 1 % of its width from
one bootstrap seed to another at 2000."""

ALL_STRUCTURES = "all"
"""The structure label of the row that pools every structure of an environment."""


@dataclass(frozen=True)
class Gap:
    """One agent's gap to the limit on one environment and structure."""

    env: str
    agent: str
    structure: str
    seeds: int  # seeds both the agent and the oracle solved
    agent_median: float  # steps
    limit_median: float  # steps
    ratio: float  # agent_median / limit_median (nan where no seed is shared)
    interval: tuple[float, float]


def _ratio_interval(agent: np.ndarray, limit: np.ndarray,
                    rng: np.random.Generator) -> tuple[float, float]:
    n = len(agent)
    picks = rng.integers(0, n, size=(BOOTSTRAP_RESAMPLES, n))
    ratios = np.median(agent[picks], axis=1) / np.median(limit[picks], axis=1)
    tail = 100 * (1 - CONFIDENCE) / 2
    lo, hi = np.percentile(ratios, [tail, 100 - tail])
    return float(lo), float(hi)


def gap_to_limit(episodes: Sequence[Episode], limit: str = ORACLE,
                 seed: int = 0) -> list[Gap]:
    """Every non-limit agent's gap to ``limit`` per environment and true structure, plus one
    row per environment pooling its structures (``structure == "all"``).

    ``seed`` seeds the bootstrap, so the intervals are reproducible.  Raises ``ValueError``
    when no episode of ``limit`` is present.
    """
    solved: dict[tuple[str, str], dict[int, tuple[str, int]]] = defaultdict(dict)
    for e in episodes:
        if e.success and e.identified_step is not None:
            solved[(e.env, e.agent)][e.seed] = (e.true_structure, e.identified_step)
    if not any(agent == limit for _, agent in {(e.env, e.agent) for e in episodes}):
        raise ValueError(f"no episode of the limit agent {limit!r} to measure gaps against")
    rng = np.random.default_rng(seed)
    rows: list[Gap] = []
    pairs = sorted({(e.env, e.agent) for e in episodes if e.agent != limit})
    for env, agent in pairs:
        reference = solved.get((env, limit), {})
        mine = solved.get((env, agent), {})
        shared = sorted(set(mine) & set(reference))
        structures = sorted({mine[s][0] for s in shared})
        for structure in [*structures, ALL_STRUCTURES]:
            seeds = [s for s in shared if structure in (ALL_STRUCTURES, mine[s][0])]
            a = np.array([mine[s][1] for s in seeds], dtype=float)
            b = np.array([reference[s][1] for s in seeds], dtype=float)
            if len(seeds) == 0:
                rows.append(Gap(env, agent, structure, 0, np.nan, np.nan, np.nan,
                                (np.nan, np.nan)))
                continue
            rows.append(Gap(env, agent, structure, len(seeds), float(np.median(a)),
                            float(np.median(b)), float(np.median(a) / np.median(b)),
                            _ratio_interval(a, b, rng)))
    return rows


def format_gaps(rows: Sequence[Gap]) -> str:
    """The gaps as a plain-text table (one line per environment, agent and structure)."""
    agent_width = column_width((g.agent for g in rows), AGENT_WIDTH)
    env_width = column_width((short_env(g.env) for g in rows), GAP_ENV_WIDTH)
    lines = [f"{'agent':<{agent_width}} {'env':<{env_width}} {'structure':<9} {'seeds':>5} "
             f"{'steps':>6} {'limit':>6} {'gap':>6}  95% interval"]
    for g in rows:
        env = short_env(g.env)
        structure = g.structure or "rigid"
        if g.seeds == 0:
            lines.append(f"{g.agent:<{agent_width}} {env:<{env_width}} {structure:<9} {0:>5}"
                         "      -      -      -")
            continue
        lines.append(f"{g.agent:<{agent_width}} {env:<{env_width}} {structure:<9} {g.seeds:>5} "
                     f"{g.agent_median:>6.0f} {g.limit_median:>6.0f} {g.ratio:>5.2f}x  "
                     f"[{g.interval[0]:.2f}, {g.interval[1]:.2f}]")
    return "\n".join(lines)
