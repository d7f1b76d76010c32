"""Every script in examples/ runs (with its quick settings) and prints what it promises."""

import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, argv: list[str]) -> None:
    """Import ``examples/<name>.py`` and call its ``main(argv)``."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(argv)


def test_every_example_is_tested():
    tested = {"custom_agent", "flat_spaces", "identify_offline", "record_video",
              "train_and_evaluate"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_custom_agent(capsys):
    run_example("custom_agent", ["--quick"])
    out = capsys.readouterr().out
    assert "circle" in out and "Scissors-v0" in out


def test_flat_spaces(capsys):
    run_example("flat_spaces", ["--envs", "2", "--steps", "5"])
    out = capsys.readouterr().out
    assert "Box(-1.0, 1.0, (8,), float32)" in out and "observations (2, 37)" in out


def test_identify_offline(tmp_path, capsys):
    poses = tmp_path / "poses.csv"
    run_example("identify_offline", ["--steps", "200", "--out", str(poses)])
    lines = poses.read_text().splitlines()
    assert lines[0] == "x,y,phi" and len(lines) == 202  # header and 201 poses
    out = capsys.readouterr().out
    assert "truth: R " in out
    assert "library: R " in out  # the scissors' one revolute joint is found
    assert f"kinexplore identify {poses}" in out


def test_record_video(tmp_path, capsys):
    pytest.importorskip("pygame")
    pytest.importorskip("moviepy")
    folder = tmp_path / "videos"
    run_example("record_video", ["--steps", "10", "--out", str(folder)])
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert str(videos[0]) in capsys.readouterr().out


@pytest.mark.slow
def test_train_and_evaluate(capsys):
    pytest.importorskip("stable_baselines3")
    run_example("train_and_evaluate", ["--quick"])
    out = capsys.readouterr().out
    assert "trained 128 steps" in out and "ppo" in out
