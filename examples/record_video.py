"""Record a video of an episode with Gymnasium's RecordVideo (needs the render extra).

``pip install "kinexplore[render]"`` brings pygame (the frames) and moviepy (the mp4).  The frame
shows the arms, the object with its joints and grasps, the identification back end's estimate as
a dashed ghost, and a text block with the step, partition, belief and load.  To record every
episode of an evaluation instead: ``kinexplore evaluate --video DIR``.

    python examples/record_video.py                    # 250 steps of Glasses-v0 into videos/
    python examples/record_video.py --steps 25 --out short_videos
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.baselines.agents import SCRIPTED_AGENTS


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="record one episode as an mp4")
    parser.add_argument("--env", default="kinexplore/Glasses-v0", help="environment id")
    parser.add_argument("--steps", type=int, default=250, help="episode length (steps)")
    parser.add_argument("--out", type=Path, default=Path("videos"), help="video folder")
    args = parser.parse_args(argv)

    # a short episode (max_episode_steps); it ends sooner if the identifier is confident
    env = gym.make(args.env, render_mode="rgb_array", max_episode_steps=args.steps)
    env = gym.wrappers.RecordVideo(env, str(args.out), name_prefix=args.env.split("/")[-1],
                                   episode_trigger=lambda episode: True, disable_logger=True)
    agent = SCRIPTED_AGENTS["paper-pipeline"](env.unwrapped.robot, seed=0)
    obs, _ = env.reset(seed=0)
    done, first = False, True
    while not done:
        action, _ = agent.predict(obs, episode_start=first)
        first = False
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()  # writes the video
    for video in sorted(args.out.glob("*.mp4")):
        print(f"wrote {video}")


if __name__ == "__main__":
    main()
