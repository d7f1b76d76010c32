"""The exploration phase under other settings: the estimator's refit cadence (common to every
agent) and when the information seeker starts designing moves (``TRUST``).

Run: python benchmarks/bench_explore_settings.py [--cadences 25 10]

It replays the seeds on which ``bench_pipeline.py`` found that exploration mattered (read from
its recorded ``results/pipeline/results.json``) for paper-pipeline, the information seeker as
shipped and the information seeker designing from its first estimate (``TRUST`` = inf), at each
refit cadence, and reports exploration steps to 1 mm / 0.5 deg (median, mean, seeds reached,
faster / slower than paper-pipeline per seed) and damage.  It answers whether the median tie in
``pipeline.txt`` is an artefact of the 25-sample cadence and whether designing earlier helps.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from types import SimpleNamespace

import numpy as np
from bench_pipeline import exploration_seeds, explore_steps
from common import RESULTS, machine, save

from kinexplore.agents.harness import evaluate
from kinexplore.baselines import info_seeking
from kinexplore.baselines.agents import SCRIPTED_AGENTS

ENV_ID = "kinexplore/Linkage-v0"
SETTINGS = (("paper-pipeline", "paper-pipeline", None),
            ("info-seeking", "info-seeking", None),
            ("info-seeking, design from the start", "info-seeking", float("inf")))
"""(label, agent, TRUST override or None for the shipped value)."""


@contextlib.contextmanager
def trust(value: float | None):
    """Temporarily replace the information seeker's TRUST (None: leave it)."""
    shipped = info_seeking.TRUST
    if value is not None:
        info_seeking.TRUST = value
    try:
        yield
    finally:
        info_seeking.TRUST = shipped


def factory(name: str, refit_every: int):
    """An agent factory whose estimator refits every ``refit_every`` new samples."""
    def make(robot, seed=None):
        agent = SCRIPTED_AGENTS[name](robot, seed=seed)
        agent.estimator.refit_every = refit_every
        return agent
    return make


def recorded_seeds() -> tuple[list[int], int]:
    """The seeds where exploration mattered in the recorded pipeline benchmark, and its
    episode length."""
    payload = json.loads((RESULTS / "pipeline" / "results.json").read_text())
    episodes = [SimpleNamespace(**e) for e in payload["episodes"]]
    limit = max(e.steps for e in episodes)
    return exploration_seeds(episodes, limit), limit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cadences", type=int, nargs="+", default=[25, 10],
                        help="refit cadences (new samples between refits) to compare")
    args = parser.parse_args()
    if any(c < 1 for c in args.cadences):
        parser.error("--cadences must be positive")
    seeds, limit = recorded_seeds()
    lines = [f"exploration steps to 1 mm / 0.5 deg on the {len(seeds)} seeds where exploration "
             f"mattered in pipeline.txt ({ENV_ID}; never = {limit} minus the search's length)"]
    record = {}
    for cadence in args.cadences:
        steps = {}
        for label, name, trust_value in SETTINGS:
            with trust(trust_value):
                episodes = []
                for s in seeds:  # one seed at a time: the seeds are not consecutive
                    eps, _ = evaluate({name: factory(name, cadence)}, [ENV_ID], 1, s,
                                      progress=sys.stderr.isatty())
                    episodes += eps
            steps[label] = [explore_steps(e, limit) for e in episodes]
            paper = steps["paper-pipeline"]
            mine = steps[label]
            row = {"median": float(np.median(mine)), "mean": float(np.mean(mine)),
                   "reached": sum(e.steps_to_tolerance is not None for e in episodes),
                   "damaged": sum(e.damaged for e in episodes),
                   "faster": sum(a < b for a, b in zip(mine, paper, strict=True)),
                   "slower": sum(a > b for a, b in zip(mine, paper, strict=True))}
            record[f"{cadence}: {label}"] = {**row, "steps": mine}
            line = (f"  refit every {cadence:>2}  {label:<36} median {row['median']:5.1f}, mean "
                    f"{row['mean']:5.1f}, reached {row['reached']}/{len(seeds)}, damaged "
                    f"{row['damaged']}")
            if label != "paper-pipeline":
                line += (f"; faster than paper-pipeline on {row['faster']}, slower on "
                         f"{row['slower']}")
            lines.append(line)
    save("explore_settings", {"machine": machine(), "seeds": seeds, "results": record},
         "\n".join(lines))


if __name__ == "__main__":
    main()
