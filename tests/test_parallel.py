"""Parallel evaluation: local processes and Ray give a serial run's episodes, in its order."""

from __future__ import annotations

import math
import os

import pytest

from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.parallel import BLAS_THREAD_VARIABLES, run_jobs
from kinexplore.agents.records import UserError
from kinexplore.baselines.agents import SCRIPTED_AGENTS
from kinexplore.cli import main

SCISSORS = "kinexplore/Scissors-v0"
SHORT = {"max_episode_steps": 30, "terminate_on_identified": False}
"""Episodes of 30 steps (1.2 s of simulated time), whether or not the identifier is confident
sooner: long enough for the scripted agents to move the chain and fit it, short enough for a
test."""
AGENTS = {name: SCRIPTED_AGENTS[name] for name in ("paper-pipeline", "random")}


def records(episodes) -> list[dict]:
    """Everything an episode records except its wall time."""
    out = []
    for e in episodes:
        d = e.public()
        d.pop("wall_time")
        out.append({**d, "error_trace": e.error_trace, "force_trace": e.force_trace})
    return out


@pytest.fixture(scope="module")
def serial():
    episodes, summary = evaluate(AGENTS, [SCISSORS], 2, seed=3, progress=False,
                                 env_kwargs=SHORT)
    return episodes, summary


def test_serial_jobs_are_in_agent_then_seed_order(serial):
    episodes, _ = serial
    assert [(e.agent, e.seed) for e in episodes] == [
        ("paper-pipeline", 3), ("paper-pipeline", 4), ("random", 3), ("random", 4)]
    assert all(e.steps == SHORT["max_episode_steps"] for e in episodes)


def test_two_workers_give_the_serial_episodes(serial):
    episodes, summary = evaluate(AGENTS, [SCISSORS], 2, seed=3, progress=False,
                                 env_kwargs=SHORT, workers=2)
    assert records(episodes) == records(serial[0])
    for row, serial_row in zip(summary["rows"], serial[1]["rows"], strict=True):
        row.pop("wall_time_s")
        assert row == {k: v for k, v in serial_row.items() if k != "wall_time_s"}


def test_ray_gives_the_serial_episodes(serial, local_ray):
    episodes, _ = evaluate(AGENTS, [SCISSORS], 2, seed=3, progress=False, env_kwargs=SHORT,
                           backend="ray")
    assert records(episodes) == records(serial[0])


def test_run_jobs_keeps_job_order_on_every_backend(local_ray):
    jobs = [9, 1, 4, 16, 0, 25]
    expected = [3.0, 1.0, 2.0, 4.0, 0.0, 5.0]
    assert run_jobs(math.sqrt, jobs, progress=False) == expected
    assert run_jobs(math.sqrt, jobs, workers=2, progress=False) == expected
    assert run_jobs(math.sqrt, jobs, backend="ray", progress=False) == expected
    assert run_jobs(math.sqrt, [], workers=2, progress=False) == []


def test_a_failing_job_raises_its_own_error(local_ray):
    with pytest.raises(ValueError, match="math domain error"):
        run_jobs(math.sqrt, [4, -1, 9], workers=2, progress=False)
    with pytest.raises(ValueError, match="math domain error"):
        run_jobs(math.sqrt, [4, -1, 9], backend="ray", progress=False)


@pytest.mark.parametrize("options, message", [
    ({"workers": 0}, "positive whole number"),
    ({"workers": 2.5}, "positive whole number"),
    ({"backend": "dask"}, "unknown backend"),
    ({"backend": "ray", "workers": 2}, "cluster's CPUs"),
    ({"address": "auto"}, "only for --backend ray"),
])
def test_bad_execution_options_are_refused(options, message):
    with pytest.raises(UserError, match=message):
        run_jobs(math.sqrt, [1], progress=False, **options)


@pytest.mark.parametrize("argv, message", [
    (["--workers", "0"], "positive whole number"),
    (["--address", "auto"], "only for --backend ray"),
])
def test_cli_refuses_bad_execution_options(argv, message, capsys):
    assert main(["evaluate", "--agent", "random", "--env", SCISSORS, *argv]) == 2
    assert message in capsys.readouterr().err


def test_missing_ray_names_the_distributed_extra(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if not installed
    assert main(["evaluate", "--agent", "random", "--env", SCISSORS, "--backend", "ray",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert 'pip install "kinexplore[distributed]"' in err and len(err.strip().splitlines()) == 1


def _blas_settings(_: int) -> dict[str, str | None]:
    return {name: os.environ.get(name) for name in BLAS_THREAD_VARIABLES}


def test_workers_start_with_one_blas_thread_and_the_parent_keeps_its_own(monkeypatch):
    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")  # a user's own choice is kept
    seen = run_jobs(_blas_settings, [0, 1], workers=2, progress=False)
    expected = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "3"}
    assert seen == [expected, expected]
    assert _blas_settings(0) == {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": None,
                                 "MKL_NUM_THREADS": "3"}
