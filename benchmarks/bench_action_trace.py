"""Fingerprints of every scripted agent's actions on one seeded episode per preset: a refactor
that should not change behaviour must leave them all equal.

For Scissors-v0 and Glasses-v0 at seed 0, each scripted agent (and random behind the safety
shield) is built from the env's public robot and plays the full default episode; the record
keeps, per agent, the steps played, a SHA-256 of the int8 ``pas`` and float32 ``move`` of
every action, and the agent's final answer (mobility, structure, constants rounded to 1e-9).

Usage::

    python benchmarks/bench_action_trace.py           # record results/action_trace.json
    python benchmarks/bench_action_trace.py --check   # compare with the record; exit 1 if moved
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import kinexplore.envs  # noqa: F401 - registers the environments
from kinexplore.agents.shield import shielded_factory
from kinexplore.baselines.agents import SCRIPTED_AGENTS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, save  # noqa: E402

ENV_IDS = ("kinexplore/Scissors-v0", "kinexplore/Glasses-v0")
SEED = 0
DIGITS = 9
"""Decimals (m, rad) kept of the reported constants: far below any tolerance, far above the
last bits a reordered float sum may move."""


def fingerprint(env_id: str, name: str, make) -> dict:
    env = gym.make(env_id)
    try:
        agent = make(env.unwrapped.robot, seed=SEED)
        obs, _ = env.reset(seed=SEED)
        digest = hashlib.sha256()
        steps, done, start = 0, False, True
        while not done:
            action, _ = agent.predict(obs, state=None, episode_start=start, deterministic=True)
            start = False
            digest.update(np.asarray(action["pas"], np.int8).tobytes())
            digest.update(np.asarray(action["move"], np.float32).tobytes())
            obs, _, terminated, truncated, _ = env.step(action)
            steps += 1
            done = terminated or truncated
    finally:
        env.close()
    report = agent.report()
    return {"steps": steps, "actions_sha256": digest.hexdigest(), "mobility": report.mobility,
            "structure": report.structure,
            "params": {k: round(float(v), DIGITS) for k, v in sorted(report.params.items())}}


def record() -> dict:
    agents = dict(SCRIPTED_AGENTS)
    agents["random-shielded"] = shielded_factory(SCRIPTED_AGENTS["random"])
    return {f"{env_id} {name}": fingerprint(env_id, name, make)
            for env_id in ENV_IDS for name, make in agents.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="compare with results/action_trace.json instead of recording")
    args = parser.parse_args()
    now = record()
    if not args.check:
        lines = [f"{key:<42} {v['steps']:4d} steps {v['actions_sha256'][:16]}"
                 for key, v in now.items()]
        save("action_trace", now, "\n".join(lines))
        return 0
    recorded = json.loads((RESULTS / "action_trace.json").read_text())
    moved = sorted(k for k in recorded.keys() | now.keys() if recorded.get(k) != now.get(k))
    for key in moved:
        print(f"moved: {key}\n  recorded {recorded.get(key)}\n  now      {now.get(key)}")
    print(f"{len(now) - len(moved)} of {len(now)} fingerprints as recorded")
    return 1 if moved else 0


if __name__ == "__main__":
    sys.exit(main())
