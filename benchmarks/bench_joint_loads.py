"""How far the loads the efforts read overstate the true load across a joint, at steady steps.

Run: python benchmarks/bench_joint_loads.py [--seeds 40] [--seed 40000] [--steps 200]

The identifier's evidence against a joint that never gave (kinexplore.identification.online.
evidence) reads, at every step where every arm joint's rate changed by at most
``STEADY_CHANGE`` since the last step, the generalized force the arms' efforts hold
(``kinexplore.envs.robot.held_force``) and from it the load across any place or axis a joint
could have.  The reading is quasi-static: the efforts also move the arms' and the object's
inertia.  On frictionless ``Linkage-v0`` objects with one joint, a free joint carries no load
in truth (no moment about a free pivot, no force along a free slide), so whatever load is read
across it is the reading's error.  Each agent in ``AGENTS`` plays ``--seeds`` development
seeds for ``--steps`` steps (the episode goes on past an identification); steps with the
joint within 5 % of its travel from a stop (which does carry load) are left out.  Recorded:
per joint kind the steady steps, the quantiles and the largest error read (N m for revolute,
N for sliding joints), against the ``STATIC_LOAD_ERROR`` the identifier subtracts.  Record:
benchmarks/results/joint_loads.txt/.json, stamped.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np
from common import save, seed_split, stamp, stamp_line

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation.harness import make_agent
from kinexplore.agents.names import agent_factory
from kinexplore.envs.linkage import link_frames
from kinexplore.envs.robot import SteadyLoad
from kinexplore.identification.online.evidence import STATIC_LOAD_ERROR
from kinexplore.identification.se2 import relative

ENV = "kinexplore/Linkage-v0"
AGENTS = ("random+shield", "info-seeking", "info-gain", "paper-circle")
STOP_MARGIN = 0.05
"""Fraction of a joint's travel from either stop within which its steps are left out."""


def true_load(base, force: np.ndarray) -> float:
    """The load the read force puts across the object's one hidden joint (its truth)."""
    world, linkage = base.world, base.linkage
    grasps = world.grasp_frames()
    frames = link_frames(linkage, grasps[0], world.object_joints())
    z = base._pose
    if linkage.structure == "R":
        point = relative(grasps[0], np.r_[frames.joint_points[0], 0.0])[:2]
        dx, dy = z[0] - point[0], z[1] - point[1]
        return float(force[2] + dx * force[1] - dy * force[0])
    c, s = math.cos(grasps[0][2]), math.sin(grasps[0][2])
    ax = frames.slide_axes[0]
    return float(force[0] * (c * ax[0] + s * ax[1]) + force[1] * (-s * ax[0] + c * ax[1]))


def play(agent_name: str, seed: int, steps: int) -> dict[str, list[float]]:
    env = gym.make(ENV, structures=("R", "P"), terminate_on_identified=False,
                   max_episode_steps=steps)
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    agent = make_agent(agent_factory(agent_name)[1], env, seed)
    reader = SteadyLoad(base.noise.effort)
    errors: dict[str, list[float]] = {"R": [], "P": []}
    for _ in range(steps):
        action, _ = agent.predict(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
        load = reader.read(*base._measured, base._pose_jac)
        (lo, hi), q = base.linkage.joint_limits[0], base.world.object_joints()[0]
        if load is None or min(q - lo, hi - q) < STOP_MARGIN * (hi - lo):
            continue
        errors[base.linkage.structure].append(abs(true_load(base, load[0])))
    return errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--seed", type=int, default=40000)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    seeds = range(args.seed, args.seed + args.seeds)
    errors: dict[str, list[float]] = {"R": [], "P": []}
    for name in AGENTS:
        for seed in seeds:
            for kind, values in play(name, seed, args.steps).items():
                errors[kind].extend(values)
    record = {"stamp": {**stamp("numpy", "pymunk", "gymnasium"), "split": seed_split(seeds)},
              "env": ENV, "agents": list(AGENTS), "seeds": [seeds[0], seeds[-1]],
              "steps": args.steps, "static_load_error": list(STATIC_LOAD_ERROR)}
    lines = [f"quasi-static load error at steady steps, free joints of {ENV}",
             stamp_line(record["stamp"]),
             f"agents {', '.join(AGENTS)}; seeds {seeds[0]}..{seeds[-1]}",
             f"{'joint':8}{'steady steps':>14}{'q50':>9}{'q99':>9}{'max':>9}{'subtracted':>12}"]
    for kind, unit, margin in (("R", "N m", STATIC_LOAD_ERROR[1]),
                               ("P", "N", STATIC_LOAD_ERROR[0])):
        values = np.array(errors[kind])
        q50, q99, top = (np.quantile(values, [0.5, 0.99]).tolist() + [float(values.max())])
        record[kind] = {"steps": len(values), "q50": q50, "q99": q99, "max": top,
                        "unit": unit}
        lines.append(f"{kind + ' (' + unit + ')':8}{len(values):>14}{q50:>9.3f}{q99:>9.3f}"
                     f"{top:>9.3f}{margin:>12.2f}")
    save("joint_loads", record, "\n".join(lines))


if __name__ == "__main__":
    main()
