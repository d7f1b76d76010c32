"""The tiers' difficulty on development seeds, and the step cost of the hidden dynamics.

Runs ``random``, ``info-seeking`` and ``random+shield`` through the evaluation harness on
``Linkage-v0`` and every tier (:data:`kinexplore.envs.registration.TIER_IDS`), the same seeds
on each, and reports success, damage and median steps to success per agent and tier.  Then it
times random actions on ``Linkage-v0`` and ``LinkageHard-v1`` in the same run (steps/s of the
whole env step, belief included, and CPU time in ``World.step``), so the hidden dynamics' cost
is a ratio against its peer.  The whole step also differs by the episode mix (random actions
seldom identify a LinkageHard-v1 object, so its episodes run longer and the belief holds more
samples); the time in ``World.step`` is the physics alone, where the hidden dynamics act.

A development check that the tiers are harder but solvable, not a record of the agents: those
are taken on the test split with >= 200 seeds.

    python benchmarks/bench_tiers.py --episodes 30 --seed 30000
    python benchmarks/bench_tiers.py --episodes 0 --speed-steps 6000 --name tiers_speed
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from common import save, stamp, stamp_line, time_calls

import kinexplore  # noqa: F401  (registers the ids)
from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.summary import format_table
from kinexplore.agents.shield import shielded_factory
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.envs.registration import TIER_IDS
from kinexplore.envs.world import World

BASE = "kinexplore/Linkage-v0"
HARD = "kinexplore/LinkageHard-v1"


def speed(env_id: str, steps: int, seed: int) -> tuple[float, float]:
    """Steps/s of uniformly random actions on ``env_id`` (resets excluded from the clock), and
    the CPU microseconds per step spent in the physics (``World.step``)."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    inner = World.step
    physics = time_calls(World, "step")
    try:
        done, elapsed = 0, 0.0
        while done < steps:
            action = env.action_space.sample()
            start = time.perf_counter()
            *_, terminated, truncated, _ = env.step(action)
            elapsed += time.perf_counter() - start
            done += 1
            if terminated or truncated:
                env.reset()
    finally:
        World.step = inner  # type: ignore[method-assign]
        env.close()
    return done / elapsed, 1e6 * physics.seconds / done


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=30,
                        help="seeds per agent and env (0: the timing only)")
    parser.add_argument("--seed", type=int, default=30000, help="first development seed")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--speed-steps", type=int, default=2000,
                        help="random steps timed per env (0: skip the timing)")
    parser.add_argument("--name", default="tiers", help="record name under results/")
    args = parser.parse_args()
    if args.seed + args.episodes > 1_000_000:
        parser.error("development seeds only (below 1,000,000)")
    agents = {"random": SCRIPTED_AGENTS["random"],
              "info-seeking": SCRIPTED_AGENTS["info-seeking"],
              "random+shield": shielded_factory(SCRIPTED_AGENTS["random"])}
    env_ids = [BASE, *TIER_IDS]
    summary: dict = {"rows": []}
    if args.episodes:
        _, summary = evaluate(agents, env_ids, args.episodes, seed=args.seed, progress=False,
                              workers=args.workers)
    rates: dict[str, float] = {}
    physics: dict[str, float] = {}
    if args.speed_steps:
        # alternate the two envs so that the machine's load falls on both alike
        runs: dict[str, list[tuple[float, float]]] = {BASE: [], HARD: []}
        for k in range(3):
            for env_id in runs:
                runs[env_id].append(speed(env_id, args.speed_steps // 3, args.seed + k))
        rates = {env_id: float(np.median([r[0] for r in rs])) for env_id, rs in runs.items()}
        physics = {env_id: float(np.median([r[1] for r in rs])) for env_id, rs in runs.items()}
    record = stamp("pymunk", "gymnasium")
    lines = [stamp_line(record)]
    if args.episodes:
        lines = [f"tiers on development seeds {args.seed}..{args.seed + args.episodes - 1} "
                 f"({args.episodes} per agent and env)", *lines, "", format_table(summary)]
    if rates:
        base, hard = rates[BASE], rates[HARD]
        lines += ["", f"random actions, median of 3 alternating runs of "
                      f"{args.speed_steps // 3} steps each:",
                  f"  whole step: Linkage-v0 {base:.0f} steps/s, LinkageHard-v1 {hard:.0f} "
                  f"steps/s (ratio {hard / base:.2f})",
                  f"  physics (World.step, CPU): Linkage-v0 {physics[BASE]:.0f} us/step, "
                  f"LinkageHard-v1 {physics[HARD]:.0f} us/step (ratio "
                  f"{physics[HARD] / physics[BASE]:.2f})"]
    payload = {"stamp": record, "seeds": [args.seed, args.seed + args.episodes - 1],
               "rows": summary["rows"], "steps_per_second": rates,
               "physics_us_per_step": physics}
    save(args.name, payload, "\n".join(lines))


if __name__ == "__main__":
    main()
