"""PPO training frames per second on kinexplore/Linkage-v0 against Pendulum-v1, in one run,
with the bound that says what a faster environment step could give.

The process starts as ``kinexplore train`` does (numpy with one BLAS thread), and Linkage-v0's
vector envs are the ones ``kinexplore train`` builds
(``kinexplore.agents.training.train.make_vec_env``).
The shipped Linkage recipe's PPO settings (MlpPolicy, one torch thread, ``n_steps`` as
``kinexplore train`` sets it for the run's envs: the same rollout over all of them) learn for
the same number of steps on: Pendulum-v1 with one environment, Linkage-v0 with one
(DummyVecEnv, ``--n-envs 1``), with ``kinexplore train``'s default (``--n-envs auto``: one env per
usable core, in subprocesses when more than one) and with as many in the native vector env
(``--vec-env native``, one process); fps is steps over the wall time of ``model.learn``.  The
machine may be shared, so the runs go in turns, ``--rounds`` times, and each keeps its fastest;
the load average is recorded.

In the one-env Linkage run the wall time inside the online identifier's updates
(``OnlineIdentifier.add``) and inside the environment's steps (``VecEnv.step_wait``) is clocked
(wall time, as the fps are):
the bounds are the fps with the identifier's time taken out, and with the whole env step cut to
Pendulum's (PPO's own cost per frame is what remains).  Goals of issue 34: Linkage-v0 at least
0.45x Pendulum-v1 with one env, and the default (2 subprocess envs on 2 cores) at least 1.7x one
env.  Usage::

    python benchmarks/bench_train_fps.py --steps 8192 --out benchmarks/results/train_fps.json
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import time
from pathlib import Path

from kinexplore.cli import serial_blas

serial_blas("train")  # before numpy loads: the BLAS that `kinexplore train` starts with

import gymnasium as gym  # noqa: E402
import torch  # noqa: E402
from common import CallTimer, stamp, stamp_line, time_calls  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from kinexplore.agents.training.train import make_vec_env as training_vec_env  # noqa: E402
from kinexplore.agents.training.train_config import AUTO, TrainConfig, load_config  # noqa: E402
from kinexplore.identification.online import OnlineIdentifier  # noqa: E402

RECIPE = (Path(__file__).resolve().parents[1] / "agents" / "training" / "configs"
          / "linkage_ppo.json")
GOAL = 0.45
"""Linkage-v0's PPO fps (one env) over Pendulum-v1's at least (issue 34)."""
DEFAULT_GOAL = 1.7
"""The default's PPO fps (2 subprocess envs on 2 cores) over one env's at least (issue 34)."""
PENDULUM = "Pendulum-v1, 1 env"
ONE = "kinexplore/Linkage-v0 (the recipe's training env), 1 env"
DEFAULT = "kinexplore/Linkage-v0, the default: {n} envs ({vec})"
NATIVE = "kinexplore/Linkage-v0, {n} envs in the native vector env"
RUNS = {ONE: (1, "dummy"), DEFAULT: (AUTO, AUTO), NATIVE: (AUTO, "native")}
"""Linkage-v0's runs, named with the default's number of envs: kinexplore train's (--n-envs,
--vec-env)."""


def run_config(config: TrainConfig, n_envs: int | str, vec_env: str) -> TrainConfig:
    """``config`` as ``kinexplore train --n-envs N --vec-env V`` runs it (``n_steps`` for N)."""
    return dataclasses.replace(config, n_envs=n_envs, vec_env=vec_env).validate().resolved()


def linkage_fps(steps: int, runs: TrainConfig,
                clocks: dict[str, CallTimer] | None = None) -> float:
    """PPO fps on the recipe's training envs of the run config ``runs``; with ``clocks``, the
    wall time of the env steps and identifier updates."""
    venv = training_vec_env(runs)
    if clocks is not None:
        add, step_wait = OnlineIdentifier.add, type(venv).step_wait
        clocks["identifier"] = time_calls(OnlineIdentifier, "add", time.perf_counter)
        clocks["env_step"] = time_calls(type(venv), "step_wait", time.perf_counter)
        try:
            return learn_fps(venv, steps, runs, runs.seed)
        finally:
            OnlineIdentifier.add = add  # type: ignore[method-assign]
            type(venv).step_wait = step_wait  # type: ignore[method-assign]
    return learn_fps(venv, steps, runs, runs.seed)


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
    parser.add_argument("--steps", type=int, default=8192)
    parser.add_argument("--rounds", type=int, default=2, help="turns of every run; fastest kept")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    recipe = load_config(RECIPE, {"seed": args.seed})
    made = {name: run_config(recipe, *how) for name, how in RUNS.items()}
    runs = {name.format(n=c.n_envs, vec=c.vec_env): c for name, c in made.items()}
    default = DEFAULT.format(n=made[DEFAULT].n_envs, vec=made[DEFAULT].vec_env)
    load_start = os.getloadavg()[0]
    fps: dict[str, float] = {}
    clocks: dict[str, float] = {}
    for _ in range(args.rounds):
        pendulum = make_vec_env(functools.partial(gym.make, "Pendulum-v1"), n_envs=1,
                                seed=args.seed, vec_env_cls=DummyVecEnv)
        fps[PENDULUM] = max(fps.get(PENDULUM, 0.0),
                            learn_fps(pendulum, args.steps, runs[ONE], args.seed))
        for name, config in runs.items():
            timers: dict[str, CallTimer] = {}
            rate = linkage_fps(args.steps, config, timers if name == ONE else None)
            if rate > fps.get(name, 0.0):
                fps[name] = rate
                if timers:
                    clocks = {k: 1e3 * t.seconds / args.steps for k, t in timers.items()}
    base, one = fps[PENDULUM], fps[ONE]
    frame_ms = 1e3 / one
    no_identifier = 1e3 / (frame_ms - clocks["identifier"])
    ppo_ms = 1e3 / base  # Pendulum's frame: PPO's own cost and a step of next to nothing
    need_ms = 1e3 / (GOAL * base) - (frame_ms - clocks["env_step"])
    lines = [f"{'environment':<58} {'PPO fps':>8} {'vs Pendulum':>11}"]
    lines += [f"{name:<58} {v:8.0f} {v / base:10.2f}x" for name, v in fps.items()]
    over_one = {name: fps[name] / one for name in runs if name != ONE}
    lines += [
        "against 1 env: " + ", ".join(f"{name.split(', ', 1)[1]} {r:.2f}x"
                                      for name, r in over_one.items()),
        f"one env, per frame: {frame_ms:.2f} ms, of which the env step {clocks['env_step']:.2f} "
        f"ms with the online identifier's updates {clocks['identifier']:.2f} ms; "
        f"Pendulum's whole frame {ppo_ms:.2f} ms",
        f"bounds: identifier free -> {no_identifier:.0f} fps ({no_identifier / base:.2f}x "
        f"Pendulum); {GOAL:g}x Pendulum needs the env step at {need_ms:.2f} ms or less "
        f"(now {clocks['env_step']:.2f} ms, and PPO's own part of the frame "
        f"{frame_ms - clocks['env_step']:.2f} ms)",
        f"goal, one env at least {GOAL:g}x Pendulum-v1: "
        f"{'met' if one / base >= GOAL else 'not met'} ({one / base:.2f}x)",
        f"goal, the default at least {DEFAULT_GOAL:g}x one env: "
        f"{'met' if over_one[default] >= DEFAULT_GOAL else 'not met'} "
        f"({over_one[default]:.2f}x)",
        f"({args.steps} steps each, fastest of {args.rounds} turns; n_steps per env "
        + ", ".join(f"{c.hyperparameters['n_steps']} on {c.n_envs}" for c in runs.values())
        + f" (a {runs[ONE].hyperparameters['n_steps']}-step rollout), batch "
        f"{runs[ONE].hyperparameters['batch_size']}, {runs[ONE].hyperparameters['n_epochs']} "
        "epochs, 1 torch thread)",
        f"load average (1 min) at the start and end: {load_start:.2f}, "
        f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"]
    source = stamp("gymnasium", "pymunk", "stable_baselines3", "torch")
    lines.append(stamp_line(source))
    text = "\n".join(lines)
    print(text)
    if args.out:
        payload = {**source, "steps": args.steps, "rounds": args.rounds, "fps": fps,
                   "ratio_to_pendulum": {k: v / base for k, v in fps.items()},
                   "over_one_env": over_one, "one_env_ms_per_frame": {
                       "frame": frame_ms, **clocks, "pendulum_frame": ppo_ms},
                   "bound_identifier_free_vs_pendulum": no_identifier / base,
                   "env_step_ms_needed_for_goal": need_ms, "goal": GOAL,
                   "default_goal": DEFAULT_GOAL,
                   "load_average_start_end": [load_start, os.getloadavg()[0]],
                   "table": lines}
        args.out.write_text(json.dumps(payload, indent=2) + "\n")


if __name__ == "__main__":
    main()
