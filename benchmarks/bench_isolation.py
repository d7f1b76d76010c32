"""The isolated runner's cost: the same episodes played in this process and from an agent's
own process, in one run.

Each shipped scripted agent of :data:`AGENTS` plays ``--episodes`` seeded episodes of each id
of :data:`ENV_IDS` twice, once in-process and once isolated
(:class:`~kinexplore.agents.evaluation.isolated.isolated_factory` with the names' own
resolver), the two plays of one episode back to back in alternating order, so that the
machine's load falls on both alike.  Every episode is timed whole (the environment made,
the agent built, every step); the outcomes of the two plays are compared (all but the wall
time).  The child of each agent is started once before the timed episodes, as a run starts
it once and reuses it; its start-up is timed apart and reported beside the ratio, with the
ratio it gives when it is charged to this run's episodes.

Usage::

    python benchmarks/bench_isolation.py [--episodes 10]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from kinexplore.agents.evaluation.harness import run_episode
from kinexplore.agents.evaluation.isolated import (
    idle_children,
    isolated_factory,
    stop_children,
)
from kinexplore.agents.names import agent_factory, factory_in_process

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import save, stamp, stamp_line  # noqa: E402

AGENTS = ("random", "info-seeking")
ENV_IDS = ("kinexplore/Scissors-v0", "kinexplore/Linkage-v0")
EPISODES = 12
"""Seeds per agent and id: 48 episodes each way, about a minute on 2 cores."""
GOAL = 0.20
"""Issue 33: the isolated runner costs at most 20 % of an episode's wall time."""


def outcome(episode: object) -> dict:
    """An episode's record without its wall time."""
    record = episode.public()  # type: ignore[attr-defined]
    record.pop("wall_time")
    return record


TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
"""Seconds of one tick of /proc's CPU times (10 ms on Linux's usual 100 Hz)."""


def cpu_of(pids: list[int]) -> float:
    """CPU seconds (user and system) the processes ``pids`` have used, from /proc."""
    total = 0
    for pid in pids:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime: the stat's 14th and 15th
    return total * TICK_S


def timed(factory: object, name: str, env_id: str, seed: int) -> tuple[float, float, dict, int]:
    """Wall and CPU seconds of one episode (CPU: this process's and its agent processes')."""
    children = idle_children()
    c0, t0 = time.process_time() + cpu_of(children), time.perf_counter()
    episode = run_episode(factory, name, env_id, seed)  # type: ignore[arg-type]
    wall = time.perf_counter() - t0
    return (wall, time.process_time() + cpu_of(children) - c0, outcome(episode),
            episode.steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=EPISODES, help="seeds per agent and id")
    parser.add_argument("--seed", type=int, default=0, help="first seed (development split)")
    args = parser.parse_args()
    load_start = os.getloadavg()[0]
    rows = []
    paired: list[float] = []  # each episode's isolated wall time over its in-process one
    starts = {}
    mismatches = []
    for name in AGENTS:
        label, here = agent_factory(name)
        there = isolated_factory(name, factory_in_process, label=label)
        t0 = time.perf_counter()  # the child's start-up: a first, short episode
        run_episode(there, label, ENV_IDS[0], args.seed, max_steps=1)
        starts[name] = time.perf_counter() - t0
        for env_id in ENV_IDS:
            wall_in = wall_out = cpu_in = cpu_out = 0.0
            steps = 0
            for k in range(args.episodes):
                seed = args.seed + k
                plays = [(here, "in"), (there, "out")]
                for factory, where in plays if k % 2 == 0 else plays[::-1]:
                    wall, cpu, record, n = timed(factory, label, env_id, seed)
                    if where == "in":
                        wall_in, steps, mine, alone = wall_in + wall, steps + n, record, wall
                        cpu_in += cpu
                    else:
                        wall_out, theirs, apart = wall_out + wall, record, wall
                        cpu_out += cpu
                paired.append(apart / alone)
                if mine != theirs:
                    mismatches.append(f"{name} {env_id} seed {seed}")
            rows.append({"agent": name, "env": env_id, "episodes": args.episodes,
                         "steps": steps, "in_process_s": wall_in, "isolated_s": wall_out,
                         "overhead": wall_out / wall_in - 1.0,
                         "in_process_cpu_s": cpu_in, "isolated_cpu_s": cpu_out,
                         "per_step_us": 1e6 * (wall_out - wall_in) / steps})
    stop_children()
    load = (load_start, os.getloadavg()[0])
    cpu_overhead = (sum(r["isolated_cpu_s"] for r in rows)
                    / sum(r["in_process_cpu_s"] for r in rows) - 1.0)
    total_in = sum(r["in_process_s"] for r in rows)
    total_out = sum(r["isolated_s"] for r in rows)
    overhead = total_out / total_in - 1.0
    with_start = (total_out + sum(starts.values())) / total_in - 1.0
    steps = sum(r["steps"] for r in rows)
    lines = [f"{'agent':<14} {'env':<12} {'episodes':>8} {'steps':>6} {'in-process s':>12} "
             f"{'isolated s':>10} {'overhead':>8} {'per step':>9}"]
    lines += [f"{r['agent']:<14} {r['env'].split('/')[-1]:<12} {r['episodes']:>8} "
              f"{r['steps']:>6} {r['in_process_s']:>12.2f} {r['isolated_s']:>10.2f} "
              f"{r['overhead']:>8.1%} {r['per_step_us']:>7.0f}us" for r in rows]
    lines += [
        "",
        f"all: {steps} steps, in-process {total_in:.2f} s, isolated {total_out:.2f} s: "
        f"overhead {overhead:.1%} of the episodes' wall time (goal <= {GOAL:.0%}), "
        f"{1e6 * (total_out - total_in) / steps:.0f} us per step; the median episode's "
        f"{float(np.median(paired)) - 1.0:.1%}",
        f"CPU (this process and the agents' processes): overhead {cpu_overhead:.1%}; load "
        f"average over the last minute {load[0]:.1f} at the start, {load[1]:.1f} at the end "
        f"({os.cpu_count()} CPUs): a waiting process woken on a busy machine waits for a core",
        "start-up of an agent's process (once per agent and run): "
        + ", ".join(f"{a} {s:.2f} s" for a, s in starts.items())
        + f"; charged to this run's {len(AGENTS) * len(ENV_IDS) * args.episodes} episodes "
        f"the overhead is {with_start:.1%}",
        "outcomes: " + ("every isolated episode equals its in-process play" if not mismatches
                        else "DIFFER: " + "; ".join(mismatches)),
    ]
    record = stamp("gymnasium", "pymunk")
    command = " ".join(["python", "benchmarks/bench_isolation.py", *sys.argv[1:]])
    payload = {"stamp": record, "command": command, "rows": rows, "overhead": overhead,
               "overhead_with_start": with_start, "start_s": starts, "goal": GOAL,
               "per_step_us": 1e6 * (total_out - total_in) / steps,
               "mean_episode_s": total_in / sum(r["episodes"] for r in rows),
               "cpu_overhead": cpu_overhead, "load_average": list(load),
               "median_episode_overhead": float(np.median(paired)) - 1.0,
               "mismatches": mismatches}
    save("isolation", payload, stamp_line(record) + "\n" + "\n".join(lines))
    if mismatches:
        sys.exit(1)


if __name__ == "__main__":
    main()
