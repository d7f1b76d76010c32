"""Steps per second of each kinexplore id (random actions), against gym-pusht's PushT-v0 and
the raw pymunk substep rate of the same scene, in one run.  For each id it also gives the rate
with the CPU time of the online identifier's updates taken out: what any work on the physics,
observation and wrappers alone could reach.

PushT runs in its own virtual environment (gym-pusht needs pymunk < 7); pass its Python with
``--pusht-python`` (create it with ``benchmarks/make_pusht_venv.sh``).  Writes a JSON record to
``--out`` and prints a table.  Usage::

    python benchmarks/bench_env.py --pusht-python ../venv-pusht/bin/python \
        --out benchmarks/results/env_speed.json
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pymunk
from common import short_commit, time_identifier

import kinexplore.envs  # noqa: F401
from kinexplore.envs import ENV_IDS


def env_rate(env_id: str, steps: int, seed: int) -> tuple[float, float]:
    """Steps per second of the environment, and what it would be without its online
    identifier's updates (their CPU time taken out): the bound of any work on the rest."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    identifier = time_identifier(env)
    start = time.perf_counter()
    cpu = time.process_time()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    return steps / wall, steps / (cpu - identifier.seconds)


def raw_substep_rate(env_id: str, substeps: int, seed: int) -> float:
    """pymunk ``space.step`` alone on the env's scene (no Python control between substeps)."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    world = env.unwrapped.world
    dt = world.config.dt
    step = world.space.step
    start = time.perf_counter()
    for _ in range(substeps):
        step(dt)
    return substeps / (time.perf_counter() - start)


def pusht_rate(python: str, steps: int, seed: int) -> float | None:
    script = Path(__file__).with_name("bench_pusht.py")
    out = subprocess.run([python, str(script), "--steps", str(steps), "--seed", str(seed)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["steps_per_s"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--substeps", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pusht-python", default=None)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    record = {"commit": short_commit(), "date": time.strftime("%Y-%m-%d"),
              "python": platform.python_version(), "pymunk": pymunk.version,
              "numpy": np.__version__, "steps": args.steps, "repeats": args.repeats,
              "envs": {}, "without_identifier": {}, "raw_pymunk_substeps_per_s": {}}
    for env_id in ENV_IDS:
        rates = [env_rate(env_id, args.steps, args.seed) for _ in range(args.repeats)]
        record["envs"][env_id] = max(r[0] for r in rates)
        record["without_identifier"][env_id] = max(r[1] for r in rates)
        record["raw_pymunk_substeps_per_s"][env_id] = max(
            raw_substep_rate(env_id, args.substeps, args.seed) for _ in range(args.repeats))
    substeps = gym.make(ENV_IDS[0]).unwrapped.world_config.substeps
    record["substeps_per_step"] = substeps
    if args.pusht_python:
        record["pusht_steps_per_s"] = max(pusht_rate(args.pusht_python, args.steps, args.seed)
                                          for _ in range(args.repeats))
    lines = [f"{'env':28s} {'steps/s':>9} {'raw pymunk substeps/s':>22} {'vs PushT':>9} "
             f"{'no identifier':>14} {'vs PushT':>9}"]
    pusht = record.get("pusht_steps_per_s")
    for env_id, rate in record["envs"].items():
        bound = record["without_identifier"][env_id]
        ratio = f"{rate / pusht:.2f}x" if pusht else "-"
        bound_ratio = f"{bound / pusht:.2f}x" if pusht else "-"
        lines.append(f"{env_id:28s} {rate:9.0f} "
                     f"{record['raw_pymunk_substeps_per_s'][env_id]:22.0f} {ratio:>9} "
                     f"{bound:14.0f} {bound_ratio:>9}")
    if pusht:
        lines.append(f"{'gym_pusht/PushT-v0 (state)':28s} {pusht:9.0f}")
    lines.append(f"({substeps} pymunk substeps per env step; best of {args.repeats}; no "
                 "identifier: CPU steps/s with the online identifier's updates taken out)")
    print("\n".join(lines))
    if args.out:
        record["table"] = lines
        Path(args.out).write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    sys.exit(main())
