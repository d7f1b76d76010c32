"""Soak test: many random steps of kinexplore/Linkage-v0; memory before and after.

Checks every observation is finite and inside its space.  Writes a JSON record to ``--out``.
Takes long at the default 10**6 steps: run it in the background.
"""

from __future__ import annotations

import argparse
import gc
import json
import resource
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from common import short_commit

import kinexplore.envs  # noqa: F401


def rss_mb() -> float:
    """Current resident set size (MB), from /proc when available."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    env = gym.make(args.env)
    env.action_space.seed(args.seed)
    env.reset(seed=args.seed)
    counts = {"episodes": 0, "damaged": 0, "physics_failures": 0, "out_of_space": 0,
              "non_finite": 0}
    failures: dict[str, int] = {}
    warm = min(20_000, args.steps // 10)
    mem = {}
    start = time.perf_counter()
    max_drift = 0.0
    for i in range(args.steps):
        if i == warm:
            gc.collect()
            mem["after_warmup_mb"] = rss_mb()
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
        if not env.observation_space.contains(obs):
            counts["out_of_space"] += 1
        if not (np.isfinite(reward) and all(np.all(np.isfinite(v)) for v in obs.values())):
            counts["non_finite"] += 1
        if np.isfinite(info["closure_drift"]):
            max_drift = max(max_drift, info["closure_drift"])
        if info["damaged"]:
            counts["damaged"] += 1
        if info["physics_failure"]:
            counts["physics_failures"] += 1
            key = info["physics_failure"].split(" ")[0:2]
            failures[" ".join(key)] = failures.get(" ".join(key), 0) + 1
        if term or trunc:
            counts["episodes"] += 1
            env.reset()
    gc.collect()
    mem["end_mb"] = rss_mb()
    seconds = time.perf_counter() - start
    record = {"commit": short_commit(), "date": time.strftime("%Y-%m-%d"),
              "env": args.env, "steps": args.steps, "seconds": round(seconds, 1),
              "steps_per_s": round(args.steps / seconds, 1), **counts,
              "failure_kinds": failures, "max_closure_drift_m": max_drift, "memory": mem,
              "memory_growth_mb": round(mem["end_mb"] - mem.get("after_warmup_mb", 0.0), 2)}
    print(json.dumps(record, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
