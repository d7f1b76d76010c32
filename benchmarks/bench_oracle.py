"""The oracle, the benchmark's measured limit: its scores per structure and what it costs.

Run: python benchmarks/bench_oracle.py [--env kinexplore/Linkage-v0] [--episodes 200]
     [--seed 20000]

The privileged oracle (kinexplore.agents.oracle) plays seeds seed, seed+1, ... (development
seeds: below 1,000,000) through the evaluation harness, which hands it the environment.  The
record gives its success rate, median steps to success (a failure counting as the budget),
damage and false identifications with their 95 % intervals, overall and per true structure,
and its cost: the CPU time of its decisions (``Oracle.predict``, its rollouts in copies of the
simulation included) over the CPU time of the environment's own steps in the same episodes
(goal: at most 10x).  The record goes to benchmarks/results/oracle_<env>.json and .txt,
stamped with the commit that produced it.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
from common import save, stamp, stamp_line

from kinexplore.agents.evaluation.harness import make_agent, play_episode
from kinexplore.agents.evaluation.summary import (
    format_table,
    median_interval,
    summarize,
    wilson_interval,
)
from kinexplore.agents.oracle import ORACLE
from kinexplore.envs.linkage_env import LinkageEnv

COST_GOAL = 10.0
"""Largest cost of an oracle episode's decisions, in units of the environment's own steps."""


class StepClock:
    """CPU time of one environment's own ``step`` calls (copies of it, stepped by the oracle's
    rollouts, are not counted)."""

    def __init__(self) -> None:
        self.target: LinkageEnv | None = None
        self.seconds = 0.0
        inner = LinkageEnv.step
        clock = self

        def step(env: LinkageEnv, action: Any) -> Any:
            start = time.process_time()
            try:
                return inner(env, action)
            finally:
                if env is clock.target:
                    clock.seconds += time.process_time() - start

        LinkageEnv.step = step  # type: ignore[method-assign]


def by_structure(episodes: list) -> list[dict]:
    """Success, median steps to success and failures per true structure."""
    rows = []
    for structure in sorted({e.true_structure for e in episodes}, key=lambda s: (len(s), s)):
        eps = [e for e in episodes if e.true_structure == structure]
        steps = [e.steps_to_success for e in eps]
        k = sum(e.success for e in eps)
        rows.append({"structure": structure or "rigid", "n": len(eps),
                     "success_rate": k / len(eps), "success_ci": list(wilson_interval(k, len(eps))),
                     "median_steps_to_success": float(np.median(steps)),
                     "median_steps_ci": list(median_interval(steps)),
                     "damaged": sum(e.damaged for e in eps),
                     "false_identifications": sum(e.false_identification for e in eps)})
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=20000)
    args = parser.parse_args()
    if args.seed + args.episodes > 1_000_000:
        parser.error("development seeds only (below 1,000,000): the test split is for the "
                     "final records")
    clock = StepClock()
    episodes, agent_seconds = [], 0.0
    for seed in range(args.seed, args.seed + args.episodes):
        env = gym.make(args.env)
        agent = make_agent(ORACLE, env, seed)
        clock.target = env.unwrapped  # type: ignore[assignment]
        inner = agent.predict

        def timed(*a: Any, _inner: Any = inner, **k: Any) -> Any:
            nonlocal agent_seconds
            start = time.process_time()
            try:
                return _inner(*a, **k)
            finally:
                agent_seconds += time.process_time() - start

        agent.predict = timed  # type: ignore[method-assign]
        episodes.append(play_episode(env, agent, ORACLE.name, args.env, seed))
        env.close()
    summary = summarize(episodes)
    structures = by_structure(episodes)
    record = stamp("pymunk", "gymnasium")
    cost = agent_seconds / clock.seconds
    lines = [f"{args.env}: the oracle (privileged) on {args.episodes} development seeds from "
             f"{args.seed}", stamp_line(record), "", format_table(summary), "",
             f"{'structure':<10} {'n':>4} {'success':>15} {'steps':>15} {'damaged':>8} "
             f"{'false id':>8}"]
    for r in structures:
        lo, hi = r["median_steps_ci"]
        low, high = r["success_ci"]
        lines.append(f"{r['structure']:<10} {r['n']:>4} "
                     f"{r['success_rate']:4.0%} [{low:.0%},{high:.0%}]"
                     f" {r['median_steps_to_success']:6.1f} [{lo:.0f},{hi:.0f}]"
                     f" {r['damaged']:>8} {r['false_identifications']:>8}")
    lines += ["", f"cost: the oracle's decisions took {agent_seconds:.1f} s of CPU, the "
              f"environment's own {sum(e.steps for e in episodes)} steps {clock.seconds:.1f} s: "
              f"{cost:.1f}x (goal: at most {COST_GOAL:.0f}x)"]
    payload = {"stamp": record, "env": args.env, "seed": args.seed, "episodes": args.episodes,
               "summary": summary, "by_structure": structures,
               "cost": {"agent_cpu_s": agent_seconds, "env_step_cpu_s": clock.seconds,
                        "ratio": cost, "goal": COST_GOAL},
               "records": [e.public() for e in episodes]}
    save(f"oracle_{args.env.split('/')[-1]}", payload, "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
