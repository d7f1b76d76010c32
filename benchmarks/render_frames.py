"""The rendered frames in docs/images: Scissors, Glasses, a P and a PR linkage, mid-episode.

Each object is driven by the scripted paper pipeline (mobility search, then the paper's
exploration) for a fixed number of steps, the episode not ending at an identification, so that
the frame shows the online identifier's posterior and its ghost.  Regenerate with (needs the
render extra)::

    python benchmarks/render_frames.py            # writes docs/images/frame_*.png
    python benchmarks/render_frames.py --out DIR  # elsewhere
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.envs.hud import status_lines
from kinexplore.envs.linkage import random_linkage

DOCS_IMAGES = Path(__file__).resolve().parent.parent / "docs" / "images"

LINKAGE_SEED = 0
"""Seed of the random P and PR linkages (both arms can hold them at episode seed 0)."""

FRAMES = {
    # name: (env id, structure of a random linkage or None for the preset, steps)
    # Steps are mid-episode, after the first fits: Scissors and the P linkage with a close
    # fit (the dashed ghost lies on the object), Glasses while its fit is still far off (the
    # ghost stands apart), the PR linkage while its slide is still uncertain.  The identifier
    # decides what the ghost shows; the script prints each frame's text block.
    "scissors": ("kinexplore/Scissors-v0", None, 40),
    "glasses": ("kinexplore/Glasses-v0", None, 240),
    "p": ("kinexplore/Linkage-v0", "P", 40),
    "pr": ("kinexplore/Linkage-v0", "PR", 60),
}


def render_frame(env_id: str, structure: str | None, steps: int, seed: int = 0):
    """The frame after ``steps`` steps of the paper pipeline, and its text block."""
    kwargs = {}
    if structure is not None:
        kwargs["linkage"] = random_linkage(np.random.default_rng(LINKAGE_SEED), (structure,))
    env = gym.make(env_id, render_mode="rgb_array", terminate_on_identified=False, **kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        agent = SCRIPTED_AGENTS["paper-pipeline"](env.unwrapped.robot, seed=seed)
        agent.reset()
        for k in range(steps):
            action, _ = agent.predict(obs, state=None, episode_start=k == 0, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                raise RuntimeError(f"{env_id} ended after {k + 1} of {steps} steps")
        return env.render(), status_lines(env.unwrapped)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DOCS_IMAGES, help="folder of the PNGs")
    args = parser.parse_args(argv)
    import pygame

    args.out.mkdir(parents=True, exist_ok=True)
    for name, (env_id, structure, steps) in FRAMES.items():
        img, lines = render_frame(env_id, structure, steps)
        path = args.out / f"frame_{name}.png"
        pygame.image.save(pygame.surfarray.make_surface(np.transpose(img, (1, 0, 2))), path)
        print(f"{path.name}: " + " | ".join(line.strip() for line in lines if line))


if __name__ == "__main__":
    main()
