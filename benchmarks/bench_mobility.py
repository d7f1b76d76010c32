"""The mobility search of section 3.2 against the strength of the outside pushes.

Run: python benchmarks/bench_mobility.py [--forces 0 0.1 0.3 1.0] [--preset-seeds 10]
     [--random-seeds 20] [--seed 2000]

For each disturbance force (N; the torque std scales with it as in the default environment,
0.02 N m per 0.3 N) the search alone (``MobilitySearch``) runs on Scissors and Glasses
(``--preset-seeds`` seeds each) and on random ``Linkage-v0`` objects (``--random-seeds``
seeds), until it decides.  The search sees the observations only; after each episode the
benchmark reads the hidden linkage to check the answer.  Recorded per episode: the mobility
found and the true one, the steps the search used, the peak load (the larger of the peak
interaction force over the damage force and torque over the damage torque; 1 is damage), damage,
and the primary set accepted.  The record goes to benchmarks/results/mobility.txt/.json,
stamped with the commit.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from common import save, stamp, stamp_line

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.baselines.mobility import MobilitySearch
from kinexplore.envs.linkage_env import linkage_env_of
from kinexplore.envs.sensors import Disturbance

ENVS = ("kinexplore/Scissors-v0", "kinexplore/Glasses-v0", "kinexplore/Linkage-v0")

BUDGET = 500
"""Steps of an episode (the registered limit): a search still running then has failed."""

TORQUE_PER_FORCE = Disturbance().torque / Disturbance().force
"""N m per N: the default disturbance's torque-to-force ratio, kept at every force."""


def run_search(env_id: str, seed: int, force: float) -> dict:
    """One episode of the search alone; the truth is read after it, for the check only."""
    env = gym.make(env_id, disturbance={"force": force, "torque": TORQUE_PER_FORCE * force},
                   terminate_on_identified=False)
    try:
        obs, _ = env.reset(seed=seed)
        base = linkage_env_of(env)
        search = MobilitySearch(base.robot.actuation)
        steps, load, damaged = 0, 0.0, False
        while steps < BUDGET:
            action = search.act(obs)
            if action is None:
                break
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            load = max(load, info["interaction_force"] / base.damage_force,
                       info["interaction_torque"] / base.damage_torque)
            damaged |= bool(info["damaged"])
            if terminated or truncated:
                break
        truth = base._truth()  # the check only; the search never saw it
        return {"env": env_id.split("/")[-1], "seed": seed, "force": force,
                "structure": truth.structure, "true_mobility": truth.p + 1,
                "found_mobility": search.result, "steps": steps, "peak_load": load,
                "damaged": damaged, "pas": list(search.pas) if search.pas else None,
                "pushes": len(search.records)}
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--forces", type=float, nargs="+", default=[0.0, 0.1, 0.3, 1.0])
    parser.add_argument("--preset-seeds", type=int, default=10)
    parser.add_argument("--random-seeds", type=int, default=20)
    parser.add_argument("--seed", type=int, default=2000, help="first seed (unseen by tests)")
    args = parser.parse_args()
    t0 = time.perf_counter()
    episodes = []
    for force in args.forces:
        for env_id in ENVS:
            n = args.random_seeds if env_id.endswith("Linkage-v0") else args.preset_seeds
            for seed in range(args.seed, args.seed + n):
                episodes.append(run_search(env_id, seed, force))
    record = {"stamp": stamp("gymnasium", "pymunk"), "args": vars(args),
              "wall_time_s": time.perf_counter() - t0, "episodes": episodes, "rows": []}
    lines = [f"Mobility search (section 3.2) against the disturbance force; seeds from "
             f"{args.seed}; budget {BUDGET} steps", stamp_line(record["stamp"]), "",
             f"{'force N':>8} {'object':<12} {'right':>7} {'steps med':>9} {'max':>5} "
             f"{'peak load':>9} {'damaged':>7} {'paper set':>9}"]
    for force in args.forces:
        for env_id in ENVS:
            name = env_id.split("/")[-1]
            rows = [e for e in episodes if e["force"] == force and e["env"] == name]
            right = sum(e["found_mobility"] == e["true_mobility"] for e in rows)
            steps = [e["steps"] for e in rows]
            paper = {"Scissors-v0": [0, 1], "Glasses-v0": [0, 1, 2]}.get(name)
            paper_set = (f"{sum(e['pas'] == paper for e in rows)}/{len(rows)}"
                         if paper else "-")
            row = {"force": force, "env": name, "episodes": len(rows), "right": right,
                   "median_steps": float(np.median(steps)), "max_steps": int(max(steps)),
                   "max_peak_load": float(max(e["peak_load"] for e in rows)),
                   "damaged": sum(e["damaged"] for e in rows), "paper_set": paper_set}
            record["rows"].append(row)
            lines.append(f"{force:>8.2f} {name:<12} {right:>3}/{len(rows):<3} "
                         f"{row['median_steps']:>9.0f} {row['max_steps']:>5} "
                         f"{row['max_peak_load']:>9.2f} {row['damaged']:>7} {paper_set:>9}")
    wrong = [e for e in episodes if e["found_mobility"] != e["true_mobility"]]
    lines += ["", "paper set: episodes whose accepted primary set is the paper's own (arm 1 "
              "for Scissors, Example 1; arm 1 plus arm 2's shoulder for Glasses, Example 2)",
              f"wrong mobility: {len(wrong)} of {len(episodes)} episodes"]
    lines += [f"  {e['env']} seed {e['seed']} at {e['force']} N: {e['structure'] or 'rigid'} "
              f"(m = {e['true_mobility']}), found {e['found_mobility']}" for e in wrong]
    lines.append(f"wall time {record['wall_time_s']:.0f} s")
    save("mobility", record, "\n".join(lines))


if __name__ == "__main__":
    main()
