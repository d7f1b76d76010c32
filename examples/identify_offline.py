"""Record relative poses from a rollout and identify the object offline.

The relative pose z = (x, y, phi) of arm 2's end effector in arm 1's is all the identification
needs; it comes from the *measured* arm joint angles (``obs["joint_pos"]``) through the public
robot model (``robot.relative_pose``).  This script lets the scripted paper pipeline explore
(mobility search, then the paper's motion), writes the poses to a CSV with columns x,y,phi -- the
format ``kinexplore identify`` reads, so your own robot's log works the same way -- and
identifies the constants twice: with the library and with the command line.

With few poses and the noise estimated from the residuals, structure selection can prefer a
chain with a spare joint (on Scissors, about 100 steps give RP, 200 give R); give the noise
when you know it (``select_structure(z, noise=...)``, ``kinexplore identify --noise``).

    python examples/identify_offline.py                  # 300 steps, poses.csv
    python examples/identify_offline.py --steps 200 --out my_poses.csv
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import gymnasium as gym
import numpy as np

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.cli import main as kinexplore_cli
from kinexplore.identification import select_structure


def record(env_id: str, steps: int, seed: int = 0) -> np.ndarray:
    """Relative poses (steps + 1, 3) seen along the motion, from measured joint angles."""
    # the episode must not end at the online identifier's identification: we identify offline
    env = gym.make(env_id, terminate_on_identified=False)
    robot = env.unwrapped.robot
    obs, _ = env.reset(seed=seed)
    poses = [robot.relative_pose(obs["joint_pos"])]
    agent = SCRIPTED_AGENTS["paper-pipeline"](robot, seed=seed)
    for t in range(steps):
        action, _ = agent.predict(obs, episode_start=t == 0)
        obs, _, terminated, truncated, _ = env.step(action)
        poses.append(robot.relative_pose(obs["joint_pos"]))
        if terminated or truncated:
            break
    truth = env.unwrapped.linkage  # read here only to print the answer beside the estimate
    env.close()
    print(f"truth: {truth.structure or 'rigid'} {truth.params}")
    return np.array(poses)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="record relative poses, identify offline")
    parser.add_argument("--env", default="kinexplore/Scissors-v0", help="environment id")
    parser.add_argument("--steps", type=int, default=300, help="steps of the rollout")
    parser.add_argument("--out", type=Path, default=Path("poses.csv"), help="CSV to write")
    args = parser.parse_args(argv)

    z = record(args.env, args.steps)
    with open(args.out, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["x", "y", "phi"])
        writer.writerows(z.tolist())
    print(f"wrote {len(z)} poses to {args.out}")

    choice = select_structure(z)  # the library: structure by BIC, then its constants
    best = choice.best
    print(f"library: {choice.structure or 'rigid'} " + ", ".join(
        f"{n} = {v:.4f} +- {s:.1e}" for n, v, s in zip(best.param_names, best.x, best.std,
                                                       strict=True)))
    print(f"command line: kinexplore identify {args.out}")
    code = kinexplore_cli(["identify", str(args.out)])
    if code:
        raise SystemExit(code)


if __name__ == "__main__":
    main()
