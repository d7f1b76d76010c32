"""PPO training frames per second on kinexplore/Linkage-v0 with 1 and 2 environments against
Pendulum-v1, in one run.

The process starts as ``kinexplore train`` does (numpy with one BLAS thread), and Linkage-v0's
vector envs are the ones ``kinexplore train`` builds
(``kinexplore.agents.training.train.make_vec_env``).
The same PPO settings (the shipped Linkage recipe's hyperparameters, MlpPolicy, one torch
thread) learn for the same number of steps: Pendulum-v1 and Linkage-v0 with one environment
(DummyVecEnv), then Linkage-v0 with two environments in subprocesses (SubprocVecEnv, what
``kinexplore train --n-envs 2`` runs); fps is steps over the wall time of ``model.learn``.
Linkage-v0 is the recipe's training environment, with the online identifier updating its
posterior at every step.  Goals: two environments at least 1.5x one, and Linkage-v0 at least
0.8x Pendulum-v1.  Usage::

    python benchmarks/bench_train_fps.py --steps 16384 \
        --out benchmarks/results/train_fps.json
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import time
from pathlib import Path

from kinexplore.cli import serial_blas

serial_blas("train")  # before numpy loads: the BLAS that `kinexplore train` starts with

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from common import short_commit  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from kinexplore.agents.training.train import make_vec_env as training_vec_env  # noqa: E402
from kinexplore.agents.training.train_config import load_config  # noqa: E402

RECIPE = (Path(__file__).resolve().parents[1] / "agents" / "training" / "configs"
          / "linkage_ppo.json")


def linkage_fps(steps: int, config, n_envs: int) -> float:
    """PPO fps on the recipe's training envs as ``kinexplore train --n-envs N`` builds them."""
    runs = dataclasses.replace(config, n_envs=n_envs,
                               vec_env="subproc" if n_envs > 1 else "dummy").validate()
    return learn_fps(training_vec_env(runs), steps, config, config.seed)


def learn_fps(venv, steps: int, config, seed: int) -> float:
    """PPO frames per second of ``model.learn`` on ``venv`` with ``config``'s settings (the
    vector env is closed afterwards)."""
    try:
        model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
                    **config.algo_kwargs())
        start = time.perf_counter()
        model.learn(total_timesteps=steps)
        return model.num_timesteps / (time.perf_counter() - start)
    finally:
        venv.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16384)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = load_config(RECIPE, {"seed": args.seed})
    pendulum = make_vec_env(functools.partial(gym.make, "Pendulum-v1"), n_envs=1,
                            seed=args.seed, vec_env_cls=DummyVecEnv)
    fps = {"Pendulum-v1, 1 env": learn_fps(pendulum, args.steps, config, args.seed),
           "kinexplore/Linkage-v0 (the recipe's training env), 1 env":
               linkage_fps(args.steps, config, 1),
           "kinexplore/Linkage-v0, 2 envs in subprocesses": linkage_fps(args.steps, config, 2)}
    base = fps["Pendulum-v1, 1 env"]
    one = fps["kinexplore/Linkage-v0 (the recipe's training env), 1 env"]
    two = fps["kinexplore/Linkage-v0, 2 envs in subprocesses"]
    lines = [f"{'environment':<62} {'PPO fps':>8} {'vs Pendulum':>11}"]
    lines += [f"{name:<62} {v:8.0f} {v / base:10.2f}x" for name, v in fps.items()]
    lines.append(f"2 envs against 1: {two / one:.2f}x (goal at least 1.5x)")
    lines.append(f"({args.steps} steps each; n_steps={config.algo_kwargs()['n_steps']} per env, "
                 f"batch {config.algo_kwargs()['batch_size']}, "
                 f"{config.algo_kwargs()['n_epochs']} epochs, 1 torch thread; "
                 f"commit {short_commit()})")
    text = "\n".join(lines)
    print(text)
    if args.out:
        payload = {"commit": short_commit(), "steps": args.steps, "fps": fps,
                   "two_envs_over_one": two / one,
                   "ratio_to_pendulum": {k: v / base for k, v in fps.items()},
                   "torch": torch.__version__, "table": lines}
        args.out.write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
