"""What the command line writes where: no progress bar in a log (stderr not a terminal)."""

from __future__ import annotations

import subprocess
import sys


def test_no_progress_bar_when_stderr_is_not_a_terminal(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "kinexplore.cli", "evaluate", "--agent",
                           "random", "--env", "kinexplore/Scissors-v0", "--episodes", "3",
                           "--workers", "1"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "\r" not in proc.stderr and "evaluate:" not in proc.stderr  # tqdm's label
    assert proc.stdout.startswith("agent ")  # the table, not a bar's last line


def test_the_readme_and_evaluate_help_give_the_command_of_the_records(capsys):
    """The command in ``evaluate --help`` is the README's, and it asks for the agents and seeds
    the README's records hold (Linkage-v0's row of benchmarks/results/limit)."""
    import json
    import re
    from pathlib import Path

    from kinexplore.cli.evaluate import README_AGENTS, reproduce_epilog

    root = Path(__file__).resolve().parents[1]
    (command,) = re.findall(r"kinexplore evaluate --env \S+ --seed \d+ --episodes \d+"
                            r"(?: --agent \S+?)+(?=[.`])", reproduce_epilog())
    assert command in (root / "README.md").read_text()
    args = command.split()
    env, seed, episodes = (args[args.index(flag) + 1] for flag in ("--env", "--seed",
                                                                   "--episodes"))
    assert tuple(args[k + 1] for k, a in enumerate(args) if a == "--agent") == README_AGENTS
    records = root / "benchmarks" / "results" / "limit" / env.split("/")[-1]
    seeds: dict[str, list[int]] = {}
    for part in records.glob("*.json"):
        if part.name != "summary.json":
            for e in json.loads(part.read_text())["episodes"]:
                assert e["env"] == env
                seeds.setdefault(e["agent"], []).append(e["seed"])
    want = list(range(int(seed), int(seed) + int(episodes)))
    assert all(sorted(seeds[a]) == want for a in README_AGENTS)
