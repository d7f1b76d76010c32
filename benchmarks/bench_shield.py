"""What the safety shield (agents/shield.py) does and does not prevent, on Scissors-v0.

1. The random agent with and without the shield on the recipes' evaluation seeds: median
   final error, damage, and the per-seed comparison, on every seed and on the seeds where
   plain random is not damaged (is the gain only the damage avoided?).  The shielded recipes'
   records score the same two agents on the same seeds beside the shielded policies.
2. Steady pushers -- one PAS and one constant move held for a whole episode, the worst a
   policy can do near the object's unknown joint limits -- with and without the shield on the
   same seeded episode: the step at which each is damaged (if it is), and its peak joint
   torque on the object.

Usage::

    python benchmarks/bench_shield.py [--episodes 20]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import kinexplore.envs  # noqa: F401 - registers the environments
from kinexplore.agents.harness import evaluate, public_robot, run_episode
from kinexplore.agents.scores import episode_scores
from kinexplore.agents.shield import ShieldedAgent, shielded_factory
from kinexplore.baselines.agents import SCRIPTED_AGENTS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import machine, save  # noqa: E402
from train_recipe import SHIELDED_RANDOM, paired  # noqa: E402

ENV_ID = "kinexplore/Scissors-v0"
PAS_SETS = ((1, 1, 0, 0), (1, 0, 1, 0), (0, 0, 1, 1))
MOVES = ((1, 1, 1, 1), (-1, -1, -1, -1), (1, -1, 1, -1), (-1, 1, -1, 1))


class SteadyPush:
    """The same PAS and move at every step (SB3's ``predict``; no report of its own)."""

    def __init__(self, pas, move) -> None:
        self.action = {"pas": np.array(pas, np.int8), "move": np.array(move, np.float32)}

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.action, state


def push(pas, move, shielded: bool, seed: int = 0) -> dict:
    """One harness episode of a steady push: its damage step (None if never; damage ends the
    episode) and peak torque."""
    agent = SteadyPush(pas, move)
    if shielded:
        agent = ShieldedAgent(agent, public_robot(ENV_ID))
    episode = run_episode(agent, "push", ENV_ID, seed)
    return {"pas": list(pas), "move": list(move), "shielded": shielded,
            "damaged_at": episode.steps if episode.damaged else None, "steps": episode.steps,
            "peak_torque_nm": episode.peak_torque}


def random_with_and_without(episodes: int, seed: int) -> tuple[list[str], dict]:
    agents = {"random": SCRIPTED_AGENTS["random"],
              SHIELDED_RANDOM: shielded_factory(SCRIPTED_AGENTS["random"])}
    played, _ = evaluate(agents, [ENV_ID], episodes, seed, progress=True)
    scores = {a: episode_scores([e for e in played if e.agent == a]) for a in agents}
    intact = {e.seed for e in played if e.agent == "random" and not e.damaged}
    kept = [e for e in played if e.seed in intact]
    versus = {"every seed": paired(played, SHIELDED_RANDOM, "random"),
              "the seeds random leaves undamaged": paired(kept, SHIELDED_RANDOM, "random")}
    lines = [f"random with and without the shield on {ENV_ID}, {episodes} seeds from {seed}"]
    lines += [f"{a:<16} median {1000 * s['median_final_error_mm']:5.1f} um, mean "
              f"{1000 * s['mean_final_error_mm']:5.1f} um, damaged {s['damaged']:.0%}"
              for a, s in scores.items()]
    lines += [f"{SHIELDED_RANDOM} vs random on {k} ({v['seeds']}): better on {v['a_better']}, "
              f"median error ratio {v['median_ratio']:.2f}" for k, v in versus.items()]
    return lines, {"scores": scores, "comparisons": versus}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    random_lines, random_payload = random_with_and_without(args.episodes, args.seed)
    rows = [push(p, m, s) for p in PAS_SETS for m in MOVES for s in (False, True)]
    lines = random_lines + [
        "", f"steady pushes on {ENV_ID} (seed 0, {len(rows) // 2} PAS x move pairs)",
        f"{'pas':<10} {'move':<14} {'plain: damaged at':>18} {'peak N m':>9} "
        f"{'shielded: damaged at':>21} {'peak N m':>9}"]
    for plain, guarded in zip(rows[::2], rows[1::2], strict=True):
        lines.append(
            f"{''.join(map(str, plain['pas'])):<10} {str(plain['move']):<14} "
            f"{str(plain['damaged_at'] or '-'):>18} {plain['peak_torque_nm']:9.1f} "
            f"{str(guarded['damaged_at'] or '-'):>21} {guarded['peak_torque_nm']:9.1f}")
    for flag, word in ((False, "plain"), (True, "shielded")):
        hit = sum(r["damaged_at"] is not None for r in rows if r["shielded"] == flag)
        lines.append(f"{word}: {hit} of {len(rows) // 2} steady pushes damage the scissors")
    save("shield", {"machine": machine(), "random": random_payload, "pushes": rows},
         "\n".join(lines))


if __name__ == "__main__":
    main()
