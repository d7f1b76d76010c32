"""Parallel evaluation: local processes and Ray give a serial run's episodes, in its order."""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time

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


class LoseFirstAttempt:
    """A job function (``fn``) whose first attempt at the job ``victim`` records its process id
    in ``attempts`` and then waits to be killed; every later attempt, and every other job, just
    runs ``fn``.  Each attempt at the victim appends its worker's pid to ``attempts``."""

    def __init__(self, fn, victim, attempts: str) -> None:
        self.fn, self.victim, self.attempts = fn, victim, attempts

    def __call__(self, job):
        if job == self.victim:
            with open(self.attempts, "a") as f:
                f.write(f"{os.getpid()}\n")
            if len(self.pids()) == 1:
                time.sleep(LOST_WORKER_WAIT)  # the test kills this process long before
        return self.fn(job)

    def pids(self) -> list[int]:
        with open(self.attempts) as f:
            return [int(line) for line in f.read().split()]


LOST_WORKER_WAIT = 120.0
"""Seconds the victim's first attempt waits for the test to kill it: beyond the test's time."""


@pytest.fixture
def ray_ships_this_module(local_ray):
    """Ray's workers cannot import a test module: its functions go to them by value."""
    local_ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield local_ray
    local_ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def kill_first_attempt(loser: LoseFirstAttempt) -> threading.Thread:
    """A thread that waits for the victim's first attempt and kills its worker (SIGKILL)."""
    def kill() -> None:
        deadline = time.monotonic() + LOST_WORKER_WAIT
        while time.monotonic() < deadline:
            if os.path.exists(loser.attempts) and loser.pids():
                os.kill(loser.pids()[0], signal.SIGKILL)
                return
            time.sleep(0.05)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread


def assert_killed_then_retried(loser: LoseFirstAttempt) -> None:
    first, *retries = loser.pids()
    assert len(retries) == 1 and retries[0] != first  # run again, in another worker
    with pytest.raises(ProcessLookupError):
        os.kill(first, 0)  # the first worker is gone


@pytest.mark.slow
def test_ray_evaluate_loses_no_episode_when_a_worker_is_killed(serial, ray_ships_this_module,
                                                                tmp_path, monkeypatch, capsys):
    from kinexplore.agents.evaluation import harness

    victim = ("random", AGENTS["random"], SCISSORS, 3, SHORT, None, None)
    loser = LoseFirstAttempt(harness._run_job, victim, str(tmp_path / "attempts"))
    monkeypatch.setattr(harness, "_run_job", loser)  # what evaluate hands to its workers
    killer = kill_first_attempt(loser)
    code = main(["evaluate", "--agent", "paper-pipeline", "--agent", "random", "--env",
                 SCISSORS, "--episodes", "2", "--seed", "3", "--env-kwargs", json.dumps(SHORT),
                 "--backend", "ray", "--json", "--no-progress"])
    killer.join(timeout=1.0)
    assert code == 0
    assert_killed_then_retried(loser)
    played = json.loads(capsys.readouterr().out)["episodes"]
    for e in played:
        e.pop("wall_time")
    expected = [e.public() for e in serial[0]]
    for e in expected:
        e.pop("wall_time")
    assert played == json.loads(json.dumps(expected))  # the serial run's, through JSON


@pytest.mark.slow
def test_without_retries_a_killed_worker_loses_its_job(ray_ships_this_module, tmp_path,
                                                       monkeypatch):
    """The control of the test above: the job survives by run_jobs' retry, not by chance."""
    from kinexplore.agents.evaluation import parallel

    monkeypatch.setattr(parallel, "RAY_TASK_RETRIES", 0)
    loser = LoseFirstAttempt(math.sqrt, 4, str(tmp_path / "attempts"))
    killer = kill_first_attempt(loser)
    with pytest.raises(ray_ships_this_module.exceptions.WorkerCrashedError):
        run_jobs(loser, [1, 4, 9], backend="ray", progress=False)
    killer.join(timeout=1.0)
    assert len(loser.pids()) == 1
