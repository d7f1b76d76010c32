"""How far the simulated chains are from their own true linkage: the model error of a fit.

Run: python benchmarks/bench_model_error.py [--seeds 20] [--seed 90000]

Each scripted agent in ``AGENTS`` plays ``--seeds`` development seeds of each id in ``ENVS``
(the default environment, its noise and pushes; the episode ends as scored).  At every pose
sample the online identifier keeps, the benchmark also reads the arms' *true* joint positions
(noise-free) and forms the relative pose from them; after the episode the true structure is
fitted to those noise-free poses by Method II from the true constants.  What remains between
that fit and the truth is the error no number of samples removes: the simulated joints' give
under the loads the agent applies (pymunk's constraints are soft), carried into the constants.
Recorded per constant kind (lengths in mm, angles in degrees): the RMS over every constant of
every episode, its quantiles and maximum, per agent and id and overall.  The environment's
``MODEL_ERROR`` (the identifier's model-error floor) is the overall RMS.  The record goes to
benchmarks/results/model_error.txt/.json, stamped with the commit.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np
from common import save, seed_split, stamp, stamp_line

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.contract import agent_seed
from kinexplore.envs.linkage_env import linkage_env_of
from kinexplore.envs.robot import RelativePose
from kinexplore.identification import identify
from kinexplore.identification.chain import chain_model
from kinexplore.identification.se2 import wrap_angle

ENVS = ("kinexplore/Linkage-v0", "kinexplore/Scissors-v0", "kinexplore/Glasses-v0")
AGENTS = ("random", "info-seeking", "paper-circle")

FIT_NOISE = (1e-6, 1e-5)
"""(m, rad) noise the noise-free fit weights its poses with: only the ratio matters."""

MIN_FIT_SAMPLES = 12
"""Fewest kept samples an episode needs for its fit (the identifier's own first fit)."""


def episode_model_error(env_id: str, agent: str, seed: int) -> dict | None:
    """One episode's model error per constant (SI), or None if it is rigid or too short."""
    env = gym.make(env_id)
    base = linkage_env_of(env)
    pose = RelativePose(base.robot)
    obs, _ = env.reset(seed=seed)
    truth = base._truth()  # the benchmark, not the agent, reads the truth
    player = SCRIPTED_AGENTS[agent](base.robot, seed=agent_seed(seed),
                                    candidates=base.candidates)
    poses = [pose(base._sim().joint_positions())]
    kept = base.identifier.n_samples
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated):
        action, _ = player.predict(obs, episode_start=steps == 0)
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if base.identifier.n_samples > kept:
            poses.append(pose(base._sim().joint_positions()))
            kept = base.identifier.n_samples
    env.close()
    model = chain_model(truth.structure)
    if model.n_params == 0 or len(poses) < MIN_FIT_SAMPLES:
        return None
    fit = identify(np.array(poses), truth.structure, x0=truth.x, noise=FIT_NOISE, warn=False)
    error = model.canonical(fit.x)[0] - model.canonical(truth.x)[0]
    error[model.angle_params] = wrap_angle(error[model.angle_params])
    return {"env": env_id.split("/")[-1], "agent": agent, "seed": seed,
            "structure": truth.structure, "samples": len(poses), "steps": steps,
            "error": dict(zip(model.param_names, map(float, error), strict=True))}


def summary(episodes: list[dict]) -> dict:
    """RMS, quantiles and maximum of |error| per constant kind: lengths mm, angles deg."""
    out = {}
    for kind, scale in (("length_mm", 1e3), ("angle_deg", math.degrees(1.0))):
        values = np.array([abs(v) * scale for e in episodes for n, v in e["error"].items()
                           if n.startswith("theta") == (kind == "angle_deg")])
        if not len(values):
            continue
        q50, q90, q99 = np.quantile(values, [0.5, 0.9, 0.99])
        out[kind] = {"constants": int(len(values)), "rms": float(np.sqrt(np.mean(values**2))),
                     "median": float(q50), "q90": float(q90), "q99": float(q99),
                     "max": float(values.max())}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds per agent and id")
    parser.add_argument("--seed", type=int, default=90000, help="first (development) seed")
    args = parser.parse_args()
    t0 = time.perf_counter()
    seeds = range(args.seed, args.seed + args.seeds)
    episodes = [e for env_id in ENVS for agent in AGENTS for seed in seeds
                if (e := episode_model_error(env_id, agent, seed)) is not None]
    groups = {f"{agent} on {env_id.split('/')[-1]}": summary(
        [e for e in episodes if e["agent"] == agent and e["env"] == env_id.split("/")[-1]])
        for env_id in ENVS for agent in AGENTS}
    overall = summary(episodes)
    record = {"stamp": {**stamp("gymnasium", "pymunk"), "split": seed_split(seeds)},
              "args": vars(args), "wall_time_s": time.perf_counter() - t0,
              "overall": overall, "groups": groups, "episodes": episodes}
    lines = [f"Model error of the simulated chains: the true structure fitted to noise-free "
             f"poses of each episode, {args.seeds} seeds from {args.seed} per agent and id",
             stamp_line(record["stamp"]), "",
             f"{'':<28} {'lengths mm: rms':>15} {'q99':>6} {'max':>6}   "
             f"{'angles deg: rms':>15} {'q99':>6} {'max':>6}"]
    for name, row in [*groups.items(), ("overall", overall)]:
        length, angle = row.get("length_mm"), row.get("angle_deg")
        cells = [f"{length['rms']:>15.3f} {length['q99']:>6.3f} {length['max']:>6.3f}"
                 if length else f"{'-':>29}",
                 f"{angle['rms']:>15.4f} {angle['q99']:>6.4f} {angle['max']:>6.4f}"
                 if angle else f"{'-':>29}"]
        lines.append(f"{name:<28} {cells[0]}   {cells[1]}")
    lines.append(f"{len(episodes)} episodes; wall time {record['wall_time_s']:.0f} s")
    save("model_error", record, "\n".join(lines))


if __name__ == "__main__":
    main()
