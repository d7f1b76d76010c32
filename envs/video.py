"""Recording episodes as mp4 videos with Gymnasium's ``RecordVideo`` (the ``render`` extra).

The ``render`` extra brings what recording needs: pygame draws the frames, moviepy (with its
own ffmpeg) encodes them.  :func:`wrap_for_video` is the one place the package wraps an
environment for recording; ``kinexplore evaluate --video DIR`` goes through it.
"""

from __future__ import annotations

import glob
import re
import warnings
from pathlib import Path

import gymnasium as gym
from gymnasium.error import DependencyNotInstalled

VIDEO_MODULES = ("pygame", "moviepy")
"""Modules a recording needs: pygame renders the frames, moviepy encodes the mp4."""


def check_video_dependencies() -> None:
    """Raise ``DependencyNotInstalled`` naming the ``render`` extra if pygame or moviepy is
    missing."""
    import importlib.util

    missing = [m for m in VIDEO_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        raise DependencyNotInstalled(
            f"recording videos needs {' and '.join(missing)}; install the render extra: "
            'pip install "kinexplore[render]"')


def wrap_for_video(env: gym.Env, video_dir: str | Path, name_prefix: str = "kinexplore"
                   ) -> gym.Env:
    """``env`` recording every episode to ``video_dir/<name_prefix>-episode-<n>.mp4``.

    ``env`` must have been made with ``render_mode="rgb_array"``.  An episode's video is
    written when the next episode starts or when the environment is closed; frames play at
    the environment's ``render_fps`` (real time).  Characters other than letters, digits,
    ``.``, ``_`` and ``-`` in ``name_prefix`` become ``-`` (an environment id has a ``/``).
    """
    if env.render_mode != "rgb_array":
        raise ValueError(f"recording needs render_mode='rgb_array', got {env.render_mode!r}")
    check_video_dependencies()
    prefix = re.sub(r"[^A-Za-z0-9._-]+", "-", name_prefix).strip("-") or "kinexplore"
    with warnings.catch_warnings():
        # RecordVideo warns of overwriting whenever the folder exists; say so only if videos
        # of this prefix are there (many episodes share one folder, each its own prefix)
        if not any(Path(video_dir).glob(f"{glob.escape(prefix)}-episode-*.mp4")):
            warnings.filterwarnings("ignore", message=".*Overwriting existing videos")
        return gym.wrappers.RecordVideo(env, str(video_dir), episode_trigger=lambda _: True,
                                        name_prefix=prefix, disable_logger=True)
