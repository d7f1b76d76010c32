"""The paper's pipeline and the information-seeking agent on unseen Linkage-v0 seeds.

Run: python benchmarks/bench_pipeline.py [--episodes 100] [--seed 1000]

Scores paper-pipeline, paper-circle, paper-line, info-seeking and random on the same seeds
(seed, seed+1, ...; the tests use seeds below 100, so these linkages are unseen) with the
evaluation harness and reports: mobility right, structure right, median worst error of the
constants (right structure only), damage, and the median steps to reach 1 mm / 0.5 deg over
the same seeds, an episode that never gets there counting as the episode length.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from common import RESULTS, machine, save

from kinexplore.agents.cmd_evaluate import write_outputs
from kinexplore.agents.harness import evaluate, format_table
from kinexplore.baselines.agents import SCRIPTED_AGENTS

AGENTS = ("paper-pipeline", "paper-circle", "paper-line", "info-seeking", "random")


PAPER = ("paper-pipeline", "paper-circle", "paper-line")
EXPLORERS = ("info-seeking", *PAPER)
"""The agents whose exploration phases are compared (they share the mobility search)."""


def by_seed(episodes, names) -> dict:
    """{agent: {seed: episode}} for the named agents."""
    return {name: {e.seed: e for e in episodes if e.agent == name} for name in names}


def explore_steps(e, limit: int) -> int:
    """Steps after the mobility search until 1 mm / 0.5 deg; never reaching it counts as the
    episode length."""
    reached = e.steps_to_tolerance if e.steps_to_tolerance is not None else limit
    return max(reached - (e.exploration_start or 0), 0)


def exploration_seeds(episodes, limit: int) -> list[int]:
    """The seeds where the (shared, identical) mobility search's own samples were not already
    enough for some agent: more than 10 exploration steps for one of them."""
    by = by_seed(episodes, EXPLORERS)
    return [s for s in by["paper-pipeline"]
            if max(explore_steps(by[n][s], limit) for n in EXPLORERS) > 10]


def exploration_phase(episodes, limit: int, extra: dict) -> list[str]:
    """Exploration steps of the information seeker and the paper's agents on the seeds where
    exploration mattered, with per-seed faster / slower counts."""
    by = by_seed(episodes, EXPLORERS)
    seeds = exploration_seeds(episodes, limit)
    lines = [f"exploration phase (after the identical mobility search) on the {len(seeds)} of "
             f"{len(by['paper-pipeline'])} seeds where the search data alone were not enough:"]
    mine = [explore_steps(by["info-seeking"][s], limit) for s in seeds]
    for name in EXPLORERS:
        steps = [explore_steps(by[name][s], limit) for s in seeds]
        med = float(np.median(steps)) if steps else None
        reached = sum(by[name][s].steps_to_tolerance is not None for s in seeds)
        extra[name]["median_exploration_steps_where_needed"] = med
        extra[name]["mean_exploration_steps_where_needed"] = (float(np.mean(steps)) if steps
                                                              else None)
        extra[name]["reached_where_needed"] = f"{reached}/{len(seeds)}"
        line = (f"  {name:<15} median {'-' if med is None else f'{med:.0f}'} steps, mean "
                f"{np.mean(steps) if steps else float('nan'):.0f}, reached {reached}/{len(seeds)}")
        if name != "info-seeking":
            faster = sum(m < o for m, o in zip(mine, steps, strict=True))
            slower = sum(m > o for m, o in zip(mine, steps, strict=True))
            extra[name]["info_seeking_faster_slower"] = [faster, slower]
            line += f"; info-seeking faster on {faster}, slower on {slower}"
        lines.append(line)
    return lines


def drift_lines(episodes) -> list[str]:
    """Physics health on every agent's runs: the peak closure drift of each episode."""
    lines = ["closure drift (largest constraint error of each episode's chain):"]
    for name in AGENTS:
        peaks = np.array([e.peak_drift for e in episodes if e.agent == name]) * 1e3
        lines.append(f"  {name:<15} median {np.median(peaks):.3f} mm, 90th percentile "
                     f"{np.percentile(peaks, 90):.3f} mm, max {peaks.max():.3f} mm, "
                     f"{int(np.sum(peaks > 0.1))} of {len(peaks)} episodes above 0.1 mm")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    args = parser.parse_args()
    agents = {name: SCRIPTED_AGENTS[name] for name in AGENTS}
    episodes, summary = evaluate(agents, [args.env], args.episodes, args.seed,
                                 progress=sys.stderr.isatty())
    limit = max(e.steps for e in episodes)
    lines = [format_table(summary), ""]
    extra = {}
    for name in AGENTS:
        eps = [e for e in episodes if e.agent == name]
        reach = [e.steps_to_tolerance if e.steps_to_tolerance is not None else limit for e in eps]
        by_structure: dict[str, list[int]] = {}
        for e in eps:
            by_structure.setdefault(e.true_structure or "rigid", []).append(
                int(e.found_structure == e.true_structure))
        extra[name] = {
            "p_right": float(np.mean([e.found_mobility == e.true_mobility for e in eps])),
            "structure_right": float(np.mean([e.found_structure == e.true_structure
                                              for e in eps])),
            "median_steps_to_tolerance_all_seeds": float(np.median(reach)),
            "damaged": int(sum(e.damaged for e in eps)),
            "structure_right_by_truth": {k: f"{sum(v)}/{len(v)}" for k, v in by_structure.items()},
        }
        x = extra[name]
        lines.append(f"{name:<15} p right {x['p_right']:.0%}, structure right "
                     f"{x['structure_right']:.0%}, damaged {x['damaged']}, median steps to "
                     f"1 mm / 0.5 deg over all seeds {x['median_steps_to_tolerance_all_seeds']:.0f}"
                     f" (never = {limit})")
        lines.append(f"{'':<15} structure right by truth: {x['structure_right_by_truth']}")
    lines += ["", *exploration_phase(episodes, limit, extra), "", *drift_lines(episodes)]
    out = RESULTS / "pipeline"
    write_outputs(out, episodes, {"episodes": [e.public() for e in episodes],
                                  "summary": summary})
    lines.append(f"\nepisodes, plots: {out.relative_to(Path(__file__).resolve().parent)}/")
    save("pipeline", {"machine": machine(), "seed": args.seed, "episodes": args.episodes,
                      "summary": summary, "agents": extra}, "\n".join(lines))


if __name__ == "__main__":
    main()
