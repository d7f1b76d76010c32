"""Nothing finished is lost: ``kinexplore evaluate`` stopped by SIGINT or SIGTERM writes what it
finished and exits 130 without a traceback, and the same command again plays only the rest, the
whole being an uninterrupted run's episodes; with worker processes too, which end with it."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from kinexplore.agents.evaluation.episode_log import EPISODES_LOG
from kinexplore.cli.common import INTERRUPTED_EXIT

from conftest import interruptible

EPISODES = 40
"""Episodes of the run: random exploration on Scissors-v0 plays one in about 0.1 s, so the run
is still going when the signal comes after the first few."""
SIGNAL_AFTER = 3
"""Episodes in the log (beyond its header) before the signal is sent."""
WAIT_S = 30.0
"""Longest wait for the log to fill or the command to end (a loaded 2-core machine)."""
VARYING = ("wall_time",)
"""What differs between two runs of the same episode: the time it took."""


def command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "kinexplore.cli", "evaluate", "--agent", "random",
            "--env", "kinexplore/Scissors-v0", "--episodes", str(EPISODES), "--out", str(out),
            *extra]


def logged(out: Path) -> int:
    """Episodes in the log (its lines but the header)."""
    path = out / EPISODES_LOG
    return max(len(path.read_text().splitlines()) - 1, 0) if path.is_file() else 0


def children(pid: int) -> set[int]:
    """The process ids whose parent is ``pid`` (Linux's /proc)."""
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.add(int(entry.name))
    return found


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet reaped, does not)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def interrupt(out: Path, signum: int, *extra: str) -> tuple[subprocess.CompletedProcess, set]:
    """Start the command, send ``signum`` once the log holds :data:`SIGNAL_AFTER` episodes;
    the finished process and the child processes it had then."""
    proc = subprocess.Popen(command(out, *extra), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    deadline = time.monotonic() + WAIT_S
    while logged(out) < SIGNAL_AFTER:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the log did not fill"
        time.sleep(0.01)
    workers = children(proc.pid)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=WAIT_S)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), workers


def episodes_of(out: Path) -> list[dict]:
    """results.json's episodes, sorted, without what varies between runs."""
    data = json.loads((out / "results.json").read_text())
    return sorted(({k: v for k, v in e.items() if k not in VARYING} for e in data["episodes"]),
                  key=lambda e: (e["env"], e["agent"], e["seed"]))


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory) -> list[dict]:
    out = tmp_path_factory.mktemp("whole")
    proc = subprocess.run(command(out, "--workers", "1"), capture_output=True, text=True,
                          timeout=2 * WAIT_S)
    assert proc.returncode == 0, proc.stderr
    assert not json.loads((out / "results.json").read_text())["partial"]
    return episodes_of(out)


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "workers"), [(signal.SIGINT, "1"), (signal.SIGTERM, "2")],
                         ids=["SIGINT-serial", "SIGTERM-2-workers"])
def test_an_interrupted_evaluation_keeps_what_it_finished_and_resumes(tmp_path, uninterrupted,
                                                                      signum, workers):
    out = tmp_path / "run"
    proc, workers_then = interrupt(out, signum, "--workers", workers)
    assert proc.returncode == INTERRUPTED_EXIT, proc.stderr
    assert "Traceback" not in proc.stderr
    (line,) = [x for x in proc.stderr.splitlines() if "interrupted" in x]
    assert signal.Signals(signum).name in line and str(out) in line
    kept = logged(out)
    assert SIGNAL_AFTER <= kept < EPISODES  # stopped mid-run, with what it finished on disk
    partial = json.loads((out / "results.json").read_text())
    assert partial["partial"] and len(partial["episodes"]) == kept
    assert all(e in uninterrupted for e in episodes_of(out))
    if workers != "1":
        assert workers_then, "the workers had started"
        assert wait_until_gone(workers_then), "a worker outlived its parent"

    again = subprocess.run(command(out, "--workers", workers), capture_output=True, text=True,
                           timeout=2 * WAIT_S)
    assert again.returncode == 0, again.stderr
    assert f"{kept} episodes played already" in again.stderr
    assert logged(out) == EPISODES  # the rest only: no episode was played twice
    assert not json.loads((out / "results.json").read_text())["partial"]
    assert episodes_of(out) == uninterrupted


def wait_until_gone(pids: set[int]) -> bool:
    deadline = time.monotonic() + WAIT_S
    while any(alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return not any(alive(pid) for pid in pids)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_parent_that_is_killed_and_the_log_keeps_their_episodes(tmp_path):
    out = tmp_path / "run"
    proc, workers = interrupt(out, signal.SIGKILL, "--workers", "2")
    assert proc.returncode == -signal.SIGKILL
    assert workers and wait_until_gone(workers), "a worker outlived its killed parent"
    assert logged(out) >= SIGNAL_AFTER  # what had finished is on disk


def test_a_log_of_another_run_is_refused_with_one_line(tmp_path, capsys):
    from kinexplore.cli import main

    from conftest import one_line_error

    args = ["evaluate", "--agent", "random", "--env", "kinexplore/Scissors-v0", "--episodes",
            "1", "--out", str(tmp_path), "--no-progress"]
    assert main(args) == 0
    capsys.readouterr()
    code = main([*args, "--env-kwargs", json.dumps({"max_episode_steps": 30})])
    captured = capsys.readouterr()
    assert code == 2 and "another run" in one_line_error(captured)


def test_a_line_cut_short_is_played_again(tmp_path, capsys):
    from kinexplore.cli import main

    args = ["evaluate", "--agent", "random", "--env", "kinexplore/Scissors-v0", "--episodes",
            "2", "--out", str(tmp_path), "--no-progress", "--json"]
    assert main(args) == 0
    whole = json.loads(capsys.readouterr().out)["episodes"]
    path = tmp_path / EPISODES_LOG
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-1] + [lines[-1][: len(lines[-1]) // 2]]))  # killed mid-line
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "1 episodes played already" in captured.err
    strip = [{k: v for k, v in e.items() if k not in VARYING} for e in whole]
    assert [{k: v for k, v in e.items() if k not in VARYING}
            for e in json.loads(captured.out)["episodes"]] == strip
