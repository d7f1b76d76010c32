"""One episode of the information-gain explorer, step by step: the belief's worst std over its
tolerance, the load and the agent's effort against its learned margin, the object's joints
against the zone the agent keeps them in, and the partitions it chose (presses: all four).

Run: python benchmarks/plot_info_gain_episode.py [--env kinexplore/Glasses-v0] [--seed 5000]
     [--name info_gain_episode]

Writes docs/images/<name>.png and its record benchmarks/results/<name>.json (stamped with the
commit).  The load is the environment's (the largest interaction force or torque of the step
over its damage threshold) and the true stops are the hidden linkage's, both read by this
script for the figure, never by the agent; the agent's effort and margin are its own, in units
of the robot's strain effort, and so are its tracked joints and its zone (each joint's offset
from the start it reads, in units of the prior's stop clearance).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from common import RESULTS, stamp

import kinexplore.envs  # noqa: F401  (registers the ids)
from kinexplore.agents.evaluation.harness import make_agent
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.baselines.base import read_belief
from kinexplore.constants import JOINT_NAMES
from kinexplore.envs.linkage_env import linkage_env_of
from kinexplore.identification.scoring import STD_FRACTION, worst_std_ratio

IMAGES = Path(__file__).resolve().parents[1] / "docs" / "images"


def play(env_id: str, seed: int) -> dict:
    """Per-step traces of one info-gain episode."""
    env = gym.make(env_id)
    agent = make_agent(SCRIPTED_AGENTS["info-gain"], env, seed)
    base = linkage_env_of(env)
    obs, _ = env.reset(seed=seed)
    strain = base.robot.actuation.strain_effort
    truth = base._truth()  # the stops and the title only
    rows = []
    first, done = True, False
    while not done:
        action, _ = agent.predict(obs, episode_start=first)
        first = False
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        belief = read_belief(obs, base.candidates)
        ratio = math.nan
        if belief is not None:
            ratio = worst_std_ratio(belief.structure, [belief.std[n] for n in belief.std])
        joints = [math.nan, math.nan]
        stops = [[math.nan, math.nan], [math.nan, math.nan]]
        if agent.known is not None and agent.history and agent.history[-1][0] == agent.known[0]:
            structure, _, (low, high) = agent.known
            centre, half = (low + high) / 2, (high - low) / 2
            offsets = (agent.history[-1][1] - centre) / half
            joints[: len(offsets)] = [float(v) for v in offsets]
            if structure == truth.structure:
                for j, (lo, hi) in enumerate(base.linkage.joint_limits):
                    stops[j] = [float((lo - centre[j]) / half[j]),
                                float((hi - centre[j]) / half[j])]
        rows.append({"worst_std_ratio": ratio, "joints": joints, "stops": stops,
                     "structure": None if belief is None else belief.structure,
                     "probability": 0.0 if belief is None else belief.probability,
                     "load": base.load(),
                     "effort": agent.risk.last / strain, "margin": agent.risk.margin / strain,
                     "pas": [int(v) for v in np.asarray(action["pas"]).reshape(-1)],
                     "identified": bool(info["identified"]), "damaged": bool(info["damaged"])})
    env.close()
    return {"env": env_id, "seed": seed, "true_structure": truth.structure, "steps": rows}


def plot(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = record["steps"]
    t = np.arange(1, len(rows) + 1)
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8.0), sharex=True,
                             gridspec_kw={"height_ratios": [2.2, 1.6, 1.6, 1.0]})
    ax = axes[0]
    ax.semilogy(t, [r["worst_std_ratio"] for r in rows], color="C0", label="worst std / tolerance")
    ax.axhline(STD_FRACTION, color="C0", ls=":", lw=1, label="identification threshold (1/3)")
    ax2 = ax.twinx()
    ax2.plot(t, [r["probability"] for r in rows], color="C2", lw=1, label="top structure prob.")
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("probability", color="C2")
    ax.set_ylabel("std / tolerance")
    ax.legend(loc="upper right", fontsize=7)
    ax = axes[1]
    ax.plot(t, [r["load"] for r in rows], color="C3", label="load (env, of damage)")
    ax.plot(t, [r["effort"] for r in rows], color="C1", lw=1, label="primary effort (agent)")
    ax.plot(t, [r["margin"] for r in rows], color="C1", ls="--", lw=1, label="learned margin")
    ax.set_ylabel("fraction")
    ax.set_ylim(0, 1.1)
    ax.legend(loc="upper right", fontsize=7)
    ax = axes[2]
    for j in range(2):
        ax.plot(t, [r["joints"][j] for r in rows], color=f"C{4 + j}", lw=1,
                label=f"object joint {j + 1} (agent's track)")
        for k in range(2):
            ax.plot(t, [r["stops"][j][k] for r in rows], color=f"C{4 + j}", ls="--", lw=0.8,
                    label="its true stops (env)" if k == 0 else None)
    ax.axhspan(-1.0, 1.0, color="0.9", zorder=0, label="zone (prior's clearance)")
    ax.set_ylabel("offset / clearance")
    ax.set_ylim(-4.0, 4.0)
    ax.legend(loc="upper right", fontsize=6, ncol=2)
    ax = axes[3]
    pas = np.array([r["pas"] for r in rows]).T
    ax.imshow(pas, aspect="auto", cmap="Greys", interpolation="nearest",
              extent=(0.5, len(rows) + 0.5, len(JOINT_NAMES) - 0.5, -0.5))
    ax.set_yticks(range(len(JOINT_NAMES)), JOINT_NAMES, fontsize=7)
    ax.set_ylabel("primary (black)")
    ax.set_xlabel("step")
    end = "identified" if rows[-1]["identified"] else "not identified"
    fig.suptitle(f"info-gain on {record['env'].split('/')[-1]} (seed {record['seed']}, "
                 f"{record['true_structure'] or 'rigid'}): {end} at step {len(rows)}, "
                 f"commit {record['stamp']['commit'][:7]}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="kinexplore/Glasses-v0")
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--name", default="info_gain_episode",
                        help="the record's and the figure's name")
    args = parser.parse_args()
    record = play(args.env, args.seed)
    record["stamp"] = stamp()
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{args.name}.json").write_text(json.dumps(record, indent=1) + "\n")
    figure = IMAGES / f"{args.name}.png"
    plot(record, figure)
    print(f"{args.env} seed {args.seed}: {len(record['steps'])} steps -> {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
