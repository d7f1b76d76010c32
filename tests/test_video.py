"""Videos: RecordVideo through wrap_for_video, the harness and ``kinexplore evaluate --video``."""

import gymnasium as gym
import numpy as np
import pytest

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.agents.evaluation import harness
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.cli import main
from kinexplore.envs.video import wrap_for_video

SHORT = 12
"""Steps per recorded episode in these tests: half a second of video at 25 fps."""


def needs_video():
    pytest.importorskip("pygame")
    pytest.importorskip("moviepy")


def test_record_video_writes_an_mp4(tmp_path):
    needs_video()
    env = gym.make("kinexplore/Scissors-v0", render_mode="rgb_array",
                   terminate_on_identified=False)
    env = wrap_for_video(env, tmp_path, "kinexplore/Scissors-v0 test")
    assert isinstance(env, gym.wrappers.RecordVideo)
    env.reset(seed=0)
    for _ in range(SHORT):
        env.step({"pas": np.array([1, 1, 1, 0]), "move": np.full(4, 0.3, np.float32)})
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert [v.name for v in videos] == ["kinexplore-Scissors-v0-test-episode-0.mp4"]
    assert videos[0].stat().st_size > 1000


def test_wrap_for_video_needs_rgb_array(tmp_path):
    env = gym.make("kinexplore/Scissors-v0")
    with pytest.raises(ValueError, match="rgb_array"):
        wrap_for_video(env, tmp_path)
    env.close()


def test_run_episode_records_the_episode(tmp_path):
    needs_video()
    env_id = "kinexplore/Scissors-v0"
    ep = harness.run_episode(SCRIPTED_AGENTS["random"], "random", env_id, 3,
                             {"terminate_on_identified": False}, max_steps=SHORT,
                             video_dir=str(tmp_path))
    assert ep.steps == SHORT
    assert [v.name for v in tmp_path.glob("*.mp4")] == [
        "random-kinexplore-Scissors-v0-seed3-episode-0.mp4"]


def test_evaluate_video_flag_records_every_episode(tmp_path, monkeypatch, capsys):
    needs_video()
    real = harness.run_episode

    def short(*args, **kwargs):
        return real(*args, **{**kwargs, "max_steps": SHORT})

    monkeypatch.setattr(harness, "run_episode", short)
    video = tmp_path / "videos"
    code = main(["evaluate", "--agent", "random", "--env", "kinexplore/Scissors-v0",
                 "--episodes", "2", "--video", str(video), "--no-progress"])
    assert code == 0
    assert sorted(v.name for v in video.glob("*.mp4")) == [
        f"random-kinexplore-Scissors-v0-seed{s}-episode-0.mp4" for s in (0, 1)]
    assert "random" in capsys.readouterr().out


def test_evaluate_video_into_a_file_is_one_line_exit_2(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("")
    assert main(["evaluate", "--agent", "random", "--video", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--video" in err and "cannot be written" in err
