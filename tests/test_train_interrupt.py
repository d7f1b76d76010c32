"""``kinexplore train`` stopped by SIGINT saves a checkpoint of what it trained and exits 130
without a traceback; ``--resume`` (no path: the latest checkpoint in ``--out``) continues the
timestep count from it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from kinexplore.agents.training.train import (  # noqa: E402
    CHECKPOINT_DIR,
    MODEL_NAME,
    latest_checkpoint,
)
from kinexplore.cli.common import INTERRUPTED_EXIT  # noqa: E402

from conftest import interruptible

ROLLOUT = 128
"""PPO steps per rollout (one environment), the unit of the counts below."""
TINY = {"n_envs": 1, "eval_every": 1000 * ROLLOUT, "eval_episodes": 1,
        "checkpoint_every": ROLLOUT, "env_kwargs": {"max_episode_steps": 40},
        "hyperparameters": {"n_steps": ROLLOUT, "batch_size": 64, "n_epochs": 1}}
"""test_train_runs' tiny recipe, evaluated only at the start (an evaluation is not what is
tested)."""
LONG = 1000 * ROLLOUT
"""Steps of the run that is interrupted: far more than it reaches before the signal."""
WAIT_S = 60.0
"""Longest wait for the first checkpoint or for the command to end (torch's start-up on a
loaded 2-core machine)."""


def command(out: Path, recipe: Path, timesteps: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "kinexplore.cli", "train", "--env", "kinexplore/Scissors-v0",
            "--timesteps", str(timesteps), "--seed", "1", "--out", str(out), "--config",
            str(recipe), *extra]


def num_timesteps(model: Path) -> int:
    """The step counter an SB3 zip holds (read from its JSON ``data``, unpickling nothing)."""
    with zipfile.ZipFile(model) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


@pytest.mark.slow
def test_an_interrupted_run_saves_a_checkpoint_and_resumes_its_count(tmp_path):
    recipe = tmp_path / "tiny.json"
    recipe.write_text(json.dumps(TINY))
    out = tmp_path / "run"
    proc = subprocess.Popen(command(out, recipe, LONG), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    deadline = time.monotonic() + WAIT_S
    while not list((out / CHECKPOINT_DIR).glob("*.zip")):  # the first rollout is trained
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no checkpoint appeared"
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == INTERRUPTED_EXIT, stderr
    assert "Traceback" not in stderr
    (line,) = stderr.strip().splitlines()
    checkpoint = latest_checkpoint(out)
    steps = num_timesteps(checkpoint)
    assert "SIGINT" in line and str(checkpoint) in line and "--resume" in line
    assert ROLLOUT <= steps < LONG
    assert checkpoint.name == f"checkpoint_{steps}_steps.zip"
    assert not (out / MODEL_NAME).exists()

    total = steps + ROLLOUT
    again = subprocess.run(command(out, recipe, total, "--resume"), capture_output=True,
                           text=True, timeout=WAIT_S)
    assert again.returncode == 0, again.stderr
    assert num_timesteps(out / MODEL_NAME) == total  # the count went on from the checkpoint


def test_a_bare_resume_without_a_checkpoint_is_one_line(tmp_path, capsys):
    from kinexplore.cli import main

    from conftest import one_line_error

    (tmp_path / "notes.txt").write_text("not a run")
    code = main(["train", "--out", str(tmp_path), "--resume", "--timesteps", "10"])
    captured = capsys.readouterr()
    assert code == 2 and "no checkpoint" in one_line_error(captured)
