"""Scores that separate explorers: rates and medians with 95 % confidence intervals, paired
per-seed comparisons, and the success-against-budget curve.

Every interval here is distribution-free and deterministic, so a record reproduces exactly:

* a rate's interval is Wilson's score interval for a binomial proportion;
* a median's interval is the pair of order statistics whose ranks the binomial(n, 1/2)
  distribution puts around the median with at least 95 % coverage;
* a paired comparison counts the seeds on which an agent succeeded in fewer steps than its
  reference, random exploration (failures count as the budget; ties are dropped), and gives
  the two-sided sign test's p-value; it is reported from :data:`MIN_PAIRED_SEEDS` shared seeds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .episode import Episode

CONFIDENCE = 0.95
"""Coverage of every interval reported."""

_Z = float(stats.norm.ppf(0.5 + CONFIDENCE / 2))


def wilson_interval(successes: int, n: int) -> tuple[float, float]:
    """Wilson's score interval for a proportion ``successes / n``."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + _Z**2 / n
    centre = (p + _Z**2 / (2 * n)) / denom
    half = _Z * math.sqrt(p * (1 - p) / n + _Z**2 / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def median_interval(values: Sequence[float]) -> tuple[float, float]:
    """Distribution-free interval for the median from order statistics (binomial ranks)."""
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return (math.nan, math.nan)
    lo = int(stats.binom.ppf((1 - CONFIDENCE) / 2, n, 0.5))
    hi = int(stats.binom.isf((1 - CONFIDENCE) / 2, n, 0.5))
    return (float(x[max(lo - 1, 0)]), float(x[min(hi, n - 1)]))


def sign_test(wins: int, losses: int) -> float:
    """Two-sided sign-test p-value of ``wins`` against ``losses`` (ties dropped)."""
    n = wins + losses
    if n == 0:
        return 1.0
    return float(stats.binomtest(wins, n, 0.5).pvalue)


def _rate(episodes: list[Episode], flag: str) -> tuple[float, list[float]]:
    k = sum(bool(getattr(e, flag)) for e in episodes)
    return k / len(episodes), list(wilson_interval(k, len(episodes)))


def summary_row(agent: str, env: str, eps: list[Episode]) -> dict[str, Any]:
    """The scores of one agent on one environment."""
    n = len(eps)
    steps = [e.steps_to_success for e in eps]
    success, success_ci = _rate(eps, "success")
    damage, damage_ci = _rate(eps, "damaged")
    false_id, false_ci = _rate(eps, "false_identification")
    return {
        "agent": agent, "env": env, "n": n, "shielded": all(e.shielded for e in eps),
        "privileged": any(e.privileged for e in eps),
        "success_rate": success, "success_ci": success_ci,
        "median_steps_to_success": float(np.median(steps)),
        "median_steps_ci": list(median_interval(steps)),
        "damage_rate": damage, "damage_ci": damage_ci,
        "false_identification_rate": false_id, "false_identification_ci": false_ci,
        "identified_rate": sum(e.identified_step is not None for e in eps) / n,
        "mobility_right": sum(e.found_mobility == e.true_mobility for e in eps) / n,
        "structure_right": sum(e.found_structure == e.true_structure for e in eps) / n,
        "median_peak_force_n": float(np.median([e.peak_force for e in eps])),
        "max_peak_force_n": float(max(e.peak_force for e in eps)),
        "physics_failures": sum(bool(e.physics_failure) for e in eps),
        "peak_drift_m": float(max(e.peak_drift for e in eps)),
        "budget": int(max(e.budget for e in eps)),
        "wall_time_s": float(sum(e.wall_time for e in eps)),
    }


MIN_PAIRED_SEEDS = 20
"""Fewest shared seeds for a paired comparison to be reported: on 20 seeds the sign test
separates two agents (p < 0.05) once one is faster on 15, on 10 only on 9; with the 2 of a
quick run every p is 0.5 or 1."""

REFERENCE_AGENT = "random"
"""The agent every other is paired against: the floor of random exploration."""
SHIELD_SUFFIX = "+shield"
"""An agent name ending in this plays behind the safety shield, and is paired against
random exploration behind it too (``random+shield``)."""


def reference_agent(agent: str) -> str:
    """The agent ``agent`` is paired against: ``random+shield`` for a shielded agent's name,
    else ``random``."""
    return REFERENCE_AGENT + SHIELD_SUFFIX if agent.endswith(SHIELD_SUFFIX) else REFERENCE_AGENT


def _by_seed(episodes: list[Episode]) -> dict[tuple[str, str], dict[int, Episode]]:
    table: dict[tuple[str, str], dict[int, Episode]] = {}
    for e in episodes:
        table.setdefault((e.env, e.agent), {})[e.seed] = e
    return table


def _pair(env: str, a: str, b: str, ours: dict[int, Episode], theirs: dict[int, Episode],
          min_seeds: int) -> dict[str, Any] | None:
    seeds = sorted(set(ours) & set(theirs))
    if len(seeds) < min_seeds:
        return None
    diff = [ours[s].steps_to_success - theirs[s].steps_to_success for s in seeds]
    wins = sum(d < 0 for d in diff)
    losses = sum(d > 0 for d in diff)
    return {"env": env, "agent": a, "versus": b, "seeds": len(seeds), "wins": wins,
            "losses": losses, "ties": len(seeds) - wins - losses,
            "sign_test_p": sign_test(wins, losses)}


def compare(episodes: list[Episode], agent: str, versus: str,
            min_seeds: int = MIN_PAIRED_SEEDS) -> list[dict[str, Any]]:
    """Per environment where both played at least ``min_seeds`` shared seeds, ``agent``
    against ``versus`` seed by seed: on how many each succeeded in fewer steps (failures count
    as the budget), ties, and the sign test's p-value."""
    table = _by_seed(episodes)
    rows = []
    for env in sorted({e.env for e in episodes}):
        if (env, agent) in table and (env, versus) in table:
            row = _pair(env, agent, versus, table[env, agent], table[env, versus], min_seeds)
            if row is not None:
                rows.append(row)
    return rows


def paired(episodes: list[Episode], min_seeds: int = MIN_PAIRED_SEEDS) -> list[dict[str, Any]]:
    """Per environment, every agent against its reference (:func:`reference_agent`) where
    both played at least ``min_seeds`` shared seeds (:func:`compare`'s rows)."""
    table = _by_seed(episodes)
    rows = []
    for env, a in sorted(table):
        b = reference_agent(a)
        if a == b or (env, b) not in table:
            continue
        row = _pair(env, a, b, table[env, a], table[env, b], min_seeds)
        if row is not None:
            rows.append(row)
    return rows


def success_curve(episodes: list[Episode], budget: int | None = None) -> dict[str, Any]:
    """Share of episodes identified successfully within t steps, t = 1..budget, with Wilson
    intervals: the headline figure's data."""
    budget = budget or max(e.budget for e in episodes)
    n = len(episodes)
    done = np.sort(np.array([e.steps_to_success for e in episodes if e.success], dtype=int))
    t = np.arange(1, budget + 1)
    counts = np.searchsorted(done, t, side="right")
    intervals = [wilson_interval(int(k), n) for k in counts]
    return {"steps": t.tolist(), "share": (counts / n).tolist(),
            "low": [lo for lo, _ in intervals], "high": [hi for _, hi in intervals]}


def summarize(episodes: list[Episode]) -> dict[str, Any]:
    """``rows``: one per agent and environment; ``paired``: the per-seed comparisons against
    the reference agent (:func:`paired`)."""
    groups: dict[tuple[str, str], list[Episode]] = {}
    for e in episodes:
        groups.setdefault((e.agent, e.env), []).append(e)
    return {"rows": [summary_row(a, env, eps) for (a, env), eps in groups.items()],
            "paired": paired(episodes), "confidence": CONFIDENCE}


AGENT_WIDTH = 22
"""Fewest characters of the table's agent column: the longest shipped agent name,
``info-seeking+shield``, with room for the privileged mark (a longer name widens it)."""
ENV_WIDTH = 13
"""Fewest characters of the table's environment column (the id without ``kinexplore/``):
``LinkageOOD-v0``'s; a longer id widens it."""
PAIR_WIDTH = 34
"""Fewest characters of the paired comparisons' first column (``AGENT vs REFERENCE``)."""
PRIVILEGED_MARK = " *"
"""What marks a privileged agent's rows in the printed table."""


def column_width(values: Iterable[str], minimum: int) -> int:
    """Characters of a text column holding ``values``: the longest of them, at least
    ``minimum`` (what the usual names take, so that their tables keep one layout).  Every
    plain-text table of agents and environments sizes its columns with it, so that a long
    name (a model's file name, say) shifts the columns after it instead of breaking them."""
    return max([minimum, *(len(v) for v in values)])


def short_env(env_id: str) -> str:
    """An environment id without its namespace, as the tables print it."""
    return env_id.split("/")[-1]


def _pct(value: float, ci: Sequence[float]) -> str:
    """A rate to a tenth of a percent (1 of 200 episodes is 0.5 %), its interval to a percent."""
    return f"{value:.1%} [{ci[0]:.0%},{ci[1]:.0%}]"


def format_table(summary: dict[str, Any]) -> str:
    """The summary as a text table (rates and medians with their 95 % intervals)."""
    names = [r["agent"] + (PRIVILEGED_MARK if r.get("privileged") else "")
             for r in summary["rows"]]
    agent_width = column_width(names, AGENT_WIDTH)
    env_width = column_width((short_env(r["env"]) for r in summary["rows"]), ENV_WIDTH)
    head = (f"{'agent':<{agent_width}} {'env':<{env_width}} {'n':>4} {'success':>17} "
            f"{'steps':>15} {'damaged':>17} {'false id':>17} {'peak N':>7}")
    lines = [head, "-" * len(head)]
    for name, r in zip(names, summary["rows"], strict=True):
        lo, hi = r["median_steps_ci"]
        steps = f"{r['median_steps_to_success']:g} [{lo:g},{hi:g}]"
        lines.append(
            f"{name:<{agent_width}} {short_env(r['env']):<{env_width}} {r['n']:>4} "
            f"{_pct(r['success_rate'], r['success_ci']):>17} "
            f"{steps:>15} "
            f"{_pct(r['damage_rate'], r['damage_ci']):>17} "
            f"{_pct(r['false_identification_rate'], r['false_identification_ci']):>17} "
            f"{r['median_peak_force_n']:7.1f}")
    lines.append("success: identified confidently, right and within 1 mm / 0.5 deg, undamaged; "
                 "steps: median steps to success (a failure counts as the budget); peak N: "
                 f"median peak interaction force; [..]: {summary['confidence']:.0%} intervals.")
    if any(r["n"] < MIN_PAIRED_SEEDS for r in summary["rows"]):
        lines.append(f"paired per-seed comparisons with {REFERENCE_AGENT} need "
                     f"{MIN_PAIRED_SEEDS} episodes per agent and environment.")
    if any(r.get("privileged") for r in summary["rows"]):
        lines.append(f"{PRIVILEGED_MARK.strip()}: privileged (reads the hidden object): the "
                     "benchmark's measured limit, not a baseline.")
    if summary.get("paired"):
        pairs = [f"{p['agent']} vs {p['versus']}" for p in summary["paired"]]
        width = column_width(pairs, PAIR_WIDTH)
        lines.append("")
        lines.append(f"{'paired (steps to success)':<{width}} {'seeds':>5} {'wins':>5} "
                     f"{'losses':>6} {'p':>8}")
        for pair, p in zip(pairs, summary["paired"], strict=True):
            lines.append(f"{pair:<{width}} {p['seeds']:>5} "
                         f"{p['wins']:>5} {p['losses']:>6} {p['sign_test_p']:8.2g}"
                         f"  ({short_env(p['env'])})")
    return "\n".join(lines)


def plot_success(episodes: list[Episode], path: str | Path, title: str = "") -> None:
    """The headline figure: success against budget, one panel per environment, one line per
    agent with its 95 % band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({e.env for e in episodes})
    agents = sorted({e.agent for e in episodes})
    privileged = {e.agent for e in episodes if e.privileged}
    ordinary = [a for a in agents if a not in privileged]
    palette = plt.cm.tab20 if len(ordinary) > 10 else plt.cm.tab10  # a colour per agent
    colours = {a: palette(i % palette.N) for i, a in enumerate(ordinary)}
    colours.update({a: (0.0, 0.0, 0.0, 1.0) for a in privileged})  # the limit, in black
    fig, axes = plt.subplots(1, len(envs), figsize=(4.6 * len(envs) + 2.2, 3.8),
                             squeeze=False, sharey=True)
    for ax, env in zip(axes[0], envs, strict=True):
        for agent in agents:
            eps = [e for e in episodes if e.env == env and e.agent == agent]
            if not eps:
                continue
            c = success_curve(eps)
            mark = f"{PRIVILEGED_MARK} (privileged)" if agent in privileged else ""
            ax.step(c["steps"], c["share"], where="post", color=colours[agent],
                    lw=2.0 if agent in privileged else 1.2,
                    ls="--" if agent in privileged else "-",
                    label=f"{agent}{mark} (n={len(eps)})")
            ax.fill_between(c["steps"], c["low"], c["high"], step="post", alpha=0.12,
                            color=colours[agent], lw=0)
        ax.set_title(env.split("/")[-1])
        ax.set_xlabel("step budget")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("identified safely within budget")
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                       borderaxespad=0.0)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
