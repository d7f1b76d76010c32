"""How low could any explorer push the final error on Scissors-v0, and would that beat random
by issue 5's margin?  An oracle bound, computed from the truth (as the harness scores).

Each agent's final error comes from the estimate its own estimator fits to at most
``MAX_SAMPLES`` relative poses.  With the encoder noise white, that estimate's error is close
to Gaussian with the covariance the information of those poses predicts (the Cramer-Rao bound
of :mod:`kinexplore.agents.information`, evaluated here at the true constants).  The script

1. plays random, paper-pipeline and info-seeking (and, with ``--model``, a trained policy) on
   the recipe's evaluation seeds, and gives for each its actual median final error beside the
   median the bound predicts for the very poses it fitted (how well the model explains the
   errors);
2. predicts the same for ideal sample sets no explorer can beat by much: ``MAX_SAMPLES`` poses
   spread evenly over the object joint's whole range, or split between its two limits (the
   D-optimal corner design; poses are only kept while moving, so no real explorer can pile
   them at the limits);
3. draws, many times over, the 20 final errors of such an ideal explorer and applies issue 5's
   margin test (median at most 0.7x random's, better on at least 15 of 20 seeds) against
   random's actual errors on the same seeds: the chance that even an ideal, never-damaging
   explorer shows the margin.

Usage::

    python benchmarks/bench_design_bound.py --episodes 20 [--model runs/<name>/model.zip]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import kinexplore.envs  # noqa: F401 - registers the environments
from kinexplore.agents.harness import public_robot, run_episode
from kinexplore.agents.information import pose_information, predicted_covariance
from kinexplore.agents.scores import final_error_mm
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.estimator import MAX_SAMPLES
from kinexplore.envs.linkage_env import pose_noise
from kinexplore.identification import chain_model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import save  # noqa: E402
from train_recipe import MARGIN_RATIO, MARGIN_SHARE  # noqa: E402

ENV_ID = "kinexplore/Scissors-v0"
AGENTS = ("random", "paper-pipeline", "info-seeking")
DRAWS = 4000
"""Gaussian draws per predicted median, and margin tests per ideal design."""


def median_worst(cov: np.ndarray, rng: np.random.Generator) -> float:
    """Median over Gaussian draws of the worst |error| (mm) given the covariance (m^2)."""
    return float(np.median(worst_draws(cov, rng, DRAWS)))


def worst_draws(cov: np.ndarray, rng: np.random.Generator, n: int) -> np.ndarray:
    """n draws of the worst |error| (mm, angles at the harness's tolerance ratio)."""
    e = rng.multivariate_normal(np.zeros(len(cov)), cov, n)
    return np.abs(e).max(axis=1) * 1e3


def ideal_designs(linkage, n: int) -> dict[str, np.ndarray]:
    """Joint values (n, 1) of the ideal sample sets over the object joint's true range."""
    (low, high), = linkage.joint_limits
    half = n // 2
    return {"evenly over the whole range": np.linspace(low, high, n)[:, None],
            "half at each limit": np.r_[np.full(half, low), np.full(n - half, high)][:, None]}


def poses_at(linkage, q: np.ndarray) -> np.ndarray:
    z, _, _ = chain_model(linkage.structure).evaluate_planes(linkage.x, np.ascontiguousarray(q.T))
    return z.T


def margin_chance(ideal_cov: np.ndarray, random_errors: list[float],
                  rng: np.random.Generator) -> tuple[float, float, float]:
    """(chance the margin is met, median ratio, median count better) over ``DRAWS`` tests."""
    seeds = len(random_errors)
    theirs = np.asarray(random_errors)
    ours = worst_draws(ideal_cov, rng, DRAWS * seeds).reshape(DRAWS, seeds)
    ratio = np.median(ours, axis=1) / np.median(theirs)
    better = (ours < theirs[None, :]).sum(axis=1)
    met = (ratio <= MARGIN_RATIO) & (better >= int(np.ceil(MARGIN_SHARE * seeds)))
    return float(met.mean()), float(np.median(ratio)), float(np.median(better))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0, help="first evaluation seed")
    parser.add_argument("--model", type=Path, help="also score this trained policy")
    parser.add_argument("--out", default="design_bound")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    robot = public_robot(ENV_ID)
    env = gym.make(ENV_ID)
    env.reset(seed=args.seed)
    linkage = env.unwrapped.linkage  # the preset: the same object on every seed
    noise = pose_noise(robot, env.unwrapped.noise.position)
    env.close()

    def predicted(z: np.ndarray) -> np.ndarray:
        return predicted_covariance(linkage.structure,
                                    pose_information(linkage.structure, linkage.x, z, noise))

    factories = {name: SCRIPTED_AGENTS[name] for name in AGENTS}
    if args.model:
        from kinexplore.agents.policies import learned_agent_factory
        factories["ppo"] = learned_agent_factory(args.model)
    rows, errors = {}, {}
    for name, factory in factories.items():
        actual, model = [], []
        for seed in range(args.seed, args.seed + args.episodes):
            agent = factory(robot, seed=seed)
            episode = run_episode(agent, name, ENV_ID, seed)
            actual.append(final_error_mm(episode))
            model.append(median_worst(predicted(agent.estimator.data()), rng))
            print(f"{name} seed {seed}: {actual[-1] * 1e3:.1f} um, bound predicts "
                  f"{model[-1] * 1e3:.1f}", file=sys.stderr, flush=True)
        errors[name] = actual
        rows[name] = {"actual_median_mm": statistics.median(actual),
                      "predicted_median_mm": statistics.median(model)}
    ideal = {}
    for label, q in ideal_designs(linkage, MAX_SAMPLES).items():
        cov = predicted(poses_at(linkage, q))
        chance, ratio, better = margin_chance(cov, errors["random"], rng)
        ideal[label] = {"predicted_median_mm": median_worst(cov, rng), "margin_chance": chance,
                        "median_ratio_to_random": ratio, "median_seeds_better": better}

    n = args.episodes
    need = int(np.ceil(MARGIN_SHARE * n))
    lines = [f"{ENV_ID}, {n} seeds from {args.seed}; errors in um, worst constant "
             "(angles at 0.5 deg per mm)",
             f"{'sample set':<34} {'actual median':>13} {'bound predicts':>14}"]
    lines += [f"{name:<34} {r['actual_median_mm'] * 1e3:13.1f} "
              f"{r['predicted_median_mm'] * 1e3:14.1f}" for name, r in rows.items()]
    lines += [f"ideal: {label:<27} {'':>13} {r['predicted_median_mm'] * 1e3:14.1f}"
              for label, r in ideal.items()]
    lines.append("")
    lines.append(f"an ideal explorer against random's actual errors ({DRAWS} draws of {n} "
                 f"episodes; margin: median <= {MARGIN_RATIO}x random's and better on >= "
                 f"{need}/{n})")
    lines += [f"  {label:<28} margin met in {r['margin_chance']:6.1%}; median ratio "
              f"{r['median_ratio_to_random']:.2f}, better on {r['median_seeds_better']:.0f}/{n}"
              for label, r in ideal.items()]
    lines.append(f"(the bound: {MAX_SAMPLES} poses at most, pose noise {noise[0] * 1e6:.0f} um / "
                 f"{noise[1] * 1e3:.2f} mrad from the 0.1 mrad encoders, at the true constants)")
    save(args.out, {"env": ENV_ID, "episodes": n, "seed": args.seed, "agents": rows,
                    "ideal": ideal, "random_errors_mm": errors["random"]}, "\n".join(lines))


if __name__ == "__main__":
    main()
