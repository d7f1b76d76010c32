"""Steps per second of gym-pusht's PushT-v0 (state observations) with random actions.

Runs in its own virtual environment (gym-pusht needs pymunk < 7): create it with
``benchmarks/make_pusht_venv.sh`` and run this file with that environment's Python.  Prints one
JSON line: {"env": "gym_pusht/PushT-v0", "steps": N, "seconds": S, "steps_per_s": R,
"cpu_steps_per_s": C} (wall-time and CPU-time rates of this process).
"""

from __future__ import annotations

import argparse
import json
import time

import gym_pusht  # noqa: F401  (registers gym_pusht/PushT-v0)
import gymnasium as gym


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = gym.make("gym_pusht/PushT-v0", obs_type="state")
    env.action_space.seed(args.seed)
    env.reset(seed=args.seed)
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(args.steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    print(json.dumps({"env": "gym_pusht/PushT-v0", "steps": args.steps,
                      "seconds": round(seconds, 3), "steps_per_s": round(args.steps / seconds, 1),
                      "cpu_steps_per_s": round(args.steps / cpu, 1)}))


if __name__ == "__main__":
    main()
