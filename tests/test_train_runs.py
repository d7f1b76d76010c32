"""``kinexplore train`` never loses a run: it refuses to write over one, TensorBoard holds every
evaluation at its own step, and a resumed run keeps its log in order and its best model."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from kinexplore import cli  # noqa: E402
from kinexplore.agents.training.train import (  # noqa: E402
    BEST_MODEL_NAME,
    EVAL_LOG,
    SUPERSEDED_EVAL_LOG,
    RunFolderError,
    prepare_run_folder,
    read_evaluations,
)
from kinexplore.agents.training.train_config import load_config, recipe_names  # noqa: E402

from conftest import one_line_error  # noqa: E402

SCISSORS = "kinexplore/Scissors-v0"
ROLLOUT = 128  # PPO steps per rollout (one environment): the unit every count below is in
EVAL_EVERY = 2 * ROLLOUT
TIMESTEPS = 3 * ROLLOUT  # not a multiple of EVAL_EVERY: the last evaluation runs at the end
TINY = {"n_envs": 1, "eval_every": EVAL_EVERY, "eval_episodes": 1, "checkpoint_every": ROLLOUT,
        # short evaluation episodes keep the test quick; what is logged does not depend on it
        "env_kwargs": {"max_episode_steps": 40},
        "hyperparameters": {"n_steps": ROLLOUT, "batch_size": 64, "n_epochs": 1}}


def train_cli(out: Path, recipe: Path, *extra: str, timesteps: int = TIMESTEPS) -> int:
    return cli.main(["train", "--env", SCISSORS, "--timesteps", str(timesteps), "--seed", "1",
                     "--out", str(out), "--config", str(recipe), "--no-progress", *extra])


@pytest.fixture(scope="module")
def recipe(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("recipe") / "tiny.json"
    path.write_text(json.dumps(TINY))
    return path


@pytest.fixture(scope="module")
def run(tmp_path_factory, recipe) -> Path:
    """A finished run of TIMESTEPS steps (about 20 s)."""
    out = tmp_path_factory.mktemp("runs") / "run"
    assert train_cli(out, recipe) == 0
    return out


def scalars(run: Path, tag: str) -> list[tuple[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points = []
    for folder in sorted((run / "tensorboard").iterdir()):
        events = EventAccumulator(str(folder))
        events.Reload()
        if tag in events.Tags()["scalars"]:
            points += [(e.step, e.value) for e in events.Scalars(tag)]
    return points


def test_tensorboard_holds_every_evaluation_at_its_step_including_the_last(run):
    records = read_evaluations(run)
    assert [r["timesteps"] for r in records] == [0, EVAL_EVERY, TIMESTEPS]
    for key in ("success_rate", "selection_score", "damage_rate"):
        points = scalars(run, f"eval/{key}")
        assert [step for step, _ in points] == [r["timesteps"] for r in records], key
        assert [value for _, value in points] == pytest.approx([r[key] for r in records])


def test_out_that_is_a_file_is_refused(tmp_path, recipe, capsys):
    blocker = tmp_path / "model.zip"
    blocker.write_text("not a folder")
    assert train_cli(blocker, recipe) == 2
    assert "existing file" in one_line_error(capsys.readouterr())
    assert blocker.read_text() == "not a folder"
    assert train_cli(blocker / "run", recipe) == 2  # a path whose parent is a file
    assert "cannot be written" in one_line_error(capsys.readouterr())


def test_a_non_empty_run_folder_is_refused_and_left_alone(run, recipe, capsys):
    before = {p: p.stat().st_mtime_ns for p in run.rglob("*")}
    assert train_cli(run, recipe) == 2
    line = one_line_error(capsys.readouterr())
    assert "not empty" in line and "--resume" in line and "--force" in line
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*")} == before
    with pytest.raises(RunFolderError):
        prepare_run_folder(run)
    assert issubclass(RunFolderError, ValueError)


def test_resume_and_force_exclude_each_other(run, recipe, capsys):
    with pytest.raises(SystemExit) as exc:
        train_cli(run, recipe, "--force", "--resume", str(run / "model.zip"))
    assert exc.value.code == 2
    assert "not allowed with" in one_line_error(capsys.readouterr())


def test_force_replaces_the_run_and_keeps_other_files(run, recipe, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(run, out)
    (out / "notes.txt").write_text("mine")
    (out / EVAL_LOG).write_text(json.dumps({"timesteps": 99999, "selection_score": 0.0}) +
                                "\n")
    assert train_cli(out, recipe, "--force", timesteps=ROLLOUT) == 0
    assert [r["timesteps"] for r in read_evaluations(out)] == [0, ROLLOUT]
    assert (out / "notes.txt").read_text() == "mine"
    assert len(list((out / "tensorboard").iterdir())) == 1  # the old run's logs went too


def test_resume_in_the_same_folder_keeps_the_best_and_the_log_in_order(run, recipe, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(run, out)
    records = read_evaluations(out)
    # the best model on record is made unbeatable, so any save after resuming would be a
    # worse model replacing a better one
    records[0].update(selection_score=0.0, saved_best=True)
    (out / EVAL_LOG).write_text("".join(json.dumps(r) + "\n" for r in records))
    best_bytes = (out / BEST_MODEL_NAME).read_bytes()
    checkpoint = out / "checkpoints" / f"checkpoint_{EVAL_EVERY}_steps.zip"
    assert train_cli(out, recipe, "--resume", str(checkpoint), timesteps=4 * ROLLOUT) == 0

    after = read_evaluations(out)
    steps = [r["timesteps"] for r in after]
    assert steps == [0, EVAL_EVERY, 2 * EVAL_EVERY]  # one run, in order, no repeated step
    assert after[:2] == records[:2]  # what came before the checkpoint is kept as it was
    superseded = read_evaluations_file(out / SUPERSEDED_EVAL_LOG)
    assert superseded == records[2:]  # the stretch trained again is kept aside, not lost
    assert not any(r.get("saved_best") for r in after[2:])
    assert (out / BEST_MODEL_NAME).read_bytes() == best_bytes


def read_evaluations_file(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_bad_checkpoint_is_one_line(run, recipe, tmp_path, capsys):
    bad = tmp_path / "checkpoint.zip"
    bad.write_bytes(b"PK\x03\x04 not a zip")
    assert train_cli(tmp_path / "new", recipe, "--resume", str(bad)) == 2
    assert "not a readable zip" in one_line_error(capsys.readouterr())


def test_shipped_recipes_resolve_by_name_from_any_folder(tmp_path, monkeypatch, capsys):
    root = Path(__file__).resolve().parents[1] / "agents" / "training" / "configs"
    monkeypatch.chdir(tmp_path)
    names = recipe_names()
    assert names == sorted(p.stem for p in root.glob("*.json"))
    for name in (names[0], f"{names[-1]}.json"):
        by_name = load_config(name, {})
        assert by_name == load_config(root / (name.removesuffix(".json") + ".json"), {})
    assert cli.main(["train", "--config", "no_such_recipe", "--out", str(tmp_path / "o")]) == 2
    line = one_line_error(capsys.readouterr())
    assert "no_such_recipe" in line and names[0] in line
