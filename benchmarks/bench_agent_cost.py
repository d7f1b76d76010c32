"""What a scripted episode costs against the bare physics of its steps, in one run.

Run: python benchmarks/bench_agent_cost.py [--episodes 10] [--seed 1000] [--agent NAME ...]

For each scripted agent and seed, the episode is played through the harness (environment with
its online identifier, observation, agent) and timed; then the same actions are replayed on a
fresh environment with the same seed and only its physics (``LinkageEnv._simulate``: the
disturbance, every pymunk substep with its servo and force reads, the health check) is timed.
The identifier draws no random numbers, so the replay is the same trajectory.  The record is the
ratio of the two CPU times, per agent (goal: at most 3x), at benchmarks/results/agent_cost.txt.

The agent's own cost is a second ratio: the CPU time of its ``predict`` calls over that of
the environment's ``step`` calls in the same episodes (goal for ``info-gain``: at most 3x).

It also says where the rest goes: the CPU time inside the online identifier's updates
(``OnlineIdentifier.add``) and inside ``reset`` (drawing the linkage and solving its start
configuration), and what the ratio would be without the identifier -- the bound that any work
on the agents, observation and wrappers alone could reach.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import gymnasium as gym
import numpy as np
from common import RESULTS, stamp, stamp_line, time_calls, time_identifier

from kinexplore.agents.evaluation.harness import make_agent
from kinexplore.baselines.agents import SCRIPTED_AGENTS

GOAL = 3.0
"""Largest cost of a scripted episode, in units of the bare physics of its steps."""


def episode_cost(name: str, env_id: str, seed: int) -> dict[str, float]:
    """CPU seconds of the whole episode, of its identifier updates, of its reset, of the
    agent's ``predict`` and the environment's ``step`` calls, and of its physics alone, and its
    steps."""
    env = gym.make(env_id)
    agent = make_agent(SCRIPTED_AGENTS[name], env, seed)
    actions = []
    timed_add = time_identifier(env)
    timed_predict = time_calls(agent, "predict")
    timed_step = time_calls(env, "step")
    t0 = time.process_time()
    obs, _ = env.reset(seed=seed)
    reset = time.process_time() - t0
    agent.reset()
    done, first = False, True
    while not done:
        action, _ = agent.predict(obs, episode_start=first)
        first = False
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    whole = time.process_time() - t0
    env.close()
    replay = gym.make(env_id).unwrapped
    replay.reset(seed=seed)
    t0 = time.process_time()
    for action in actions:
        replay._simulate(action)
    physics = time.process_time() - t0
    return {"episode_cpu_s": whole, "identifier_cpu_s": timed_add.seconds, "reset_cpu_s": reset,
            "agent_cpu_s": timed_predict.seconds, "step_cpu_s": timed_step.seconds,
            "physics_cpu_s": physics, "steps": len(actions)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--agent", action="append", choices=sorted(SCRIPTED_AGENTS),
                        help="a scripted agent to measure (default: every one)")
    parser.add_argument("--name", default="agent_cost", help="record file stem under results/")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    rows = {}
    for name in args.agent or SCRIPTED_AGENTS:
        total: dict[str, float] = {}
        for k in range(args.episodes):
            for key, value in episode_cost(name, args.env, args.seed + k).items():
                total[key] = total.get(key, 0.0) + value
        physics = total["physics_cpu_s"]
        total["ratio"] = total["episode_cpu_s"] / physics
        total["ratio_without_identifier"] = (
            total["episode_cpu_s"] - total["identifier_cpu_s"]) / physics
        total["agent_over_step"] = total["agent_cpu_s"] / total["step_cpu_s"]
        rows[name] = total
    lines = [f"{args.env}, {args.episodes} seeds from {args.seed}",
             f"{'agent':<16} {'steps':>6} {'episode s':>10} {'identifier':>10} {'reset':>6} "
             f"{'physics s':>10} {'ratio':>6} {'no id':>6} {'agent/step':>10}"]
    for name, r in rows.items():
        lines.append(f"{name:<16} {r['steps']:>6.0f} {r['episode_cpu_s']:10.2f} "
                     f"{r['identifier_cpu_s']:10.2f} {r['reset_cpu_s']:6.2f} "
                     f"{r['physics_cpu_s']:10.2f} {r['ratio']:5.2f}x "
                     f"{r['ratio_without_identifier']:5.2f}x {r['agent_over_step']:9.2f}x")
    lines.append("identifier: CPU s inside OnlineIdentifier.add; reset: inside env.reset; "
                 "no id: the ratio without the identifier's share; agent/step: CPU s of the "
                 "agent's predict calls over the environment's step calls")
    worst = max(r["ratio"] for r in rows.values())
    lines.append(f"worst {worst:.2f}x of the bare physics (goal at most {GOAL:g}x): "
                 f"{'met' if worst <= GOAL else 'NOT met'}; CPU time of this process")
    load = [load_start, os.getloadavg()[0]]
    lines.append(f"load average (1 min) at the start and end: {load[0]:.2f}, {load[1]:.2f} on "
                 f"{os.cpu_count()} CPUs")
    source = stamp("gymnasium", "pymunk")
    lines.append(stamp_line(source))
    text = "\n".join(lines)
    print(text)
    (RESULTS / f"{args.name}.txt").write_text(text + "\n")
    (RESULTS / f"{args.name}.json").write_text(json.dumps(
        {**source, "rows": rows, "episodes": args.episodes, "seed": args.seed,
         "env": args.env, "load_average_start_end": load}, indent=2) + "\n")
    return 0 if np.isfinite(worst) else 1


if __name__ == "__main__":
    sys.exit(main())
