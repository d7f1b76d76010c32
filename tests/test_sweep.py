"""Sweeps: 2 configs x 2 training seeds trained and scored on a local Ray, resumed, aggregated."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from kinexplore.agents.training.sweep import (  # noqa: E402
    SCORE_NAME,
    aggregate,
    iqm,
    iqm_interval,
    read_sweep,
)
from kinexplore.cli import main  # noqa: E402

TINY = {"timesteps": 128, "n_envs": 1, "eval_episodes": 0, "checkpoint_every": 1000,
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}}
"""Two PPO updates of 64 steps: enough to train, save and load a model."""
SWEEP = {"configs": {"tiny": TINY, "tiny-wide": {**TINY, "hyperparameters": {
    **TINY["hyperparameters"], "policy_kwargs": {"net_arch": [16]}}}},
    "episodes": 2, "eval_seed": 500, "eval_env_kwargs": {"max_episode_steps": 15}}


@pytest.fixture(scope="module")
def swept(tmp_path_factory, local_ray):
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "sweep.json").write_text(json.dumps(SWEEP))
    out = folder / "out"
    argv = ["sweep", "--config", str(folder / "sweep.json"), "--out", str(out),
            "--train-seeds", "0,1", "--backend", "ray", "--json", "--no-progress"]
    return folder, out, argv


def run(argv, capsys) -> dict:
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return json.loads(captured.out)


def test_sweep_trains_scores_and_aggregates_every_run_on_ray(swept, capsys):
    _, out, argv = swept
    result = run(argv, capsys)
    assert result["runs_done_before"] == 0 and result["train_seeds"] == [0, 1]
    assert set(result["configs"]) == {"tiny", "tiny-wide"}
    for name, row in result["configs"].items():
        assert row["runs"] == 2
        low, high = row["iqm_ci"]
        assert low <= row["iqm_steps_to_success"] <= high
        for seed in (0, 1):
            run_dir = out / name / f"seed_{seed}"
            saved = json.loads((run_dir / "config.json").read_text())
            assert saved["seed"] == seed and saved["timesteps"] == TINY["timesteps"]
            score = json.loads((run_dir / SCORE_NAME).read_text())
            assert [e["seed"] for e in score["episodes"]] == [500, 501]
            assert all(e["steps"] == 15 for e in score["episodes"])
    assert json.loads((out / "sweep.json").read_text()) == result


def test_sweep_resumes_without_redoing_finished_runs(swept, capsys):
    _, out, argv = swept
    before = run(argv, capsys)  # the first test's runs, or trained now if it ran alone
    model = out / "tiny" / "seed_1" / "model.zip"
    stamp = model.stat().st_mtime_ns
    (out / "tiny" / "seed_1" / SCORE_NAME).unlink()  # as if interrupted while scoring
    training = out / "tiny-wide" / "seed_0"
    for name in (SCORE_NAME, "model.zip"):  # as if interrupted while training
        (training / name).unlink()
    assert (training / "config.json").is_file()  # a partial run's folder is not empty
    again = run(argv, capsys)
    assert again["runs_done_before"] == 2
    assert model.stat().st_mtime_ns == stamp  # the model was kept, only scored again
    assert (training / "model.zip").is_file()  # trained again from the start
    assert again["configs"] == before["configs"]  # seeded runs: the same scores


def test_sweep_refuses_to_mix_settings_in_one_folder(swept, capsys):
    folder, out, argv = swept
    run(argv, capsys)
    other = {**SWEEP, "episodes": 3}
    (folder / "other.json").write_text(json.dumps(other))
    argv = [*argv]
    argv[argv.index("--config") + 1] = str(folder / "other.json")
    assert main(argv) == 2
    assert "holds a run of other settings" in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    ({}, "'configs' must map"),
    ({"configs": {"a": {"learning_rat": 1}}}, "unknown config keys: learning_rat"),
    ({"configs": {"a": "missing.json"}}, "no shipped recipe of that name"),
    ({"configs": {"a/b": {}}}, "cannot name a folder"),
    ({"configs": {"a": {}}, "train_seeds": [1, 1]}, "must differ"),
    ({"configs": {"a": {}}, "episodes": 0}, "episodes must be"),
    ({"configs": {"a": {}}, "budget": 3}, "unknown sweep keys: budget"),
    ({"configs": {"a": {"env": "kinexplore/Nope-v0"}}}, "unknown environment .* expected one "
     "of .*kinexplore/LinkageHard-v1"),
    ({"configs": {"a": {"env": "kinexplore/LinkageHard-v0"}}}, "Please use "
     "`kinexplore/LinkageHard-v1`"),
])
def test_bad_sweep_files_are_one_line_errors(tmp_path, content, message):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(content))
    with pytest.raises(ValueError, match=message):  # UserError and ConfigError alike
        read_sweep(path)


def test_a_sweep_takes_the_tiers_and_the_flat_variants(tmp_path):
    path = tmp_path / "sweep.json"
    tiers = {"hard": {"env": "kinexplore/LinkageHard-v1"},
             "fragile-flat": {"env": "kinexplore/LinkageFragileFlat-v0"}}
    path.write_text(json.dumps({"configs": tiers}))
    assert read_sweep(path).configs == tiers


def test_shipped_recipes_are_found_by_name(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"configs": {"ppo": "linkage_ppo.json", "named": "linkage_ppo"}}))
    sweep = read_sweep(path, train_seeds=[4])
    assert sweep.train_seeds == (4,) and sweep.configs["ppo"]["env"] == "kinexplore/Linkage-v0"
    assert sweep.configs["named"] == sweep.configs["ppo"]


def test_bad_train_seeds_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({"configs": {"a": {}}}))
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "o"),
                 "--train-seeds", "0,x"]) == 2
    assert "--train-seeds must be whole numbers" in capsys.readouterr().err


def test_iqm_is_rliables_and_its_interval_brackets_it():
    rng = np.random.default_rng(0)
    scores = rng.lognormal(size=(3, 10))
    metrics = pytest.importorskip("rliable.metrics")
    assert iqm(scores) == pytest.approx(metrics.aggregate_iqm(scores))
    low, high = iqm_interval(scores, np.random.default_rng(1))
    assert low < iqm(scores) < high
    # identical runs leave nothing to resample: the interval is the point
    same = np.tile(scores[:1], (3, 1))
    assert iqm_interval(same, np.random.default_rng(1)) == pytest.approx((iqm(same),) * 2)


def test_aggregate_reads_the_runs():
    runs = [{"steps_to_success": [1.0, 2.0], "success": [True, False],
             "damaged": [False, True]},
            {"steps_to_success": [3.0, 4.0], "success": [True, True],
             "damaged": [False, False]}]
    row = aggregate(runs)
    assert row["runs"] == 2 and row["damaged"] == 0.25
    assert row["run_success_rate"] == [0.5, 1.0]
    assert row["iqm_steps_to_success"] == pytest.approx(2.5)


def test_local_workers_train_the_runs_ray_trained(swept, capsys, tmp_path):
    folder, out, argv = swept
    on_ray = run(argv, capsys)
    local = [*argv]
    local[local.index("--out") + 1] = str(tmp_path / "local")
    local[local.index("--backend"):local.index("--backend") + 2] = ["--workers", "2"]
    assert run(local, capsys)["configs"] == on_ray["configs"]  # seeded runs: the same scores
    for name in SWEEP["configs"]:
        ours = json.loads((tmp_path / "local" / name / "seed_1" / SCORE_NAME).read_text())
        theirs = json.loads((out / name / "seed_1" / SCORE_NAME).read_text())
        strip = [{k: v for k, v in e.items() if k != "wall_time"} for e in ours["episodes"]]
        assert strip == [{k: v for k, v in e.items() if k != "wall_time"}
                         for e in theirs["episodes"]]


def finished_runs(out) -> dict[str, int]:
    """The score files of a sweep folder, with their modification times."""
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.glob(f"*/*/{SCORE_NAME}")}


RUNS = len(SWEEP["configs"]) * 2
"""Runs of the swept fixture's sweep (two training seeds)."""
KILL_DEADLINE = 600.0
"""Seconds the killed sweep may take to finish its first run before the test gives up (a run
takes seconds on an idle machine; on 2 cores shared with two evaluations it took over 60 s)."""


@pytest.mark.slow
def test_a_killed_sweep_started_again_skips_its_finished_runs(swept, capsys, tmp_path):
    folder, out, argv = swept
    whole = run(argv, capsys)  # the uninterrupted sweep (the fixture's, or trained now)
    ray = pytest.importorskip("ray")
    address = ray.get_runtime_context().gcs_address  # the tests' Ray, shared with the command
    again = [*argv]
    again[again.index("--out") + 1] = str(tmp_path / "out")
    killed = tmp_path / "out"
    command = subprocess.Popen([sys.executable, "-m", "kinexplore.cli", *again, "--address",
                                address], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + KILL_DEADLINE
    while not finished_runs(killed) and command.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(command.pid, signal.SIGKILL)  # mid-run: one run has finished, others have not
    _, err = command.communicate()
    assert command.returncode == -signal.SIGKILL, err.decode()
    time.sleep(1.0)  # the cluster stops the dead command's jobs
    done = finished_runs(killed)
    assert 1 <= len(done) < RUNS
    resumed = run(again, capsys)
    assert resumed["runs_done_before"] == len(done)
    assert {k: v for k, v in finished_runs(killed).items() if k in done} == done  # not redone
    assert len(finished_runs(killed)) == RUNS
    assert resumed["configs"] == whole["configs"]  # seeded runs: the uninterrupted scores
