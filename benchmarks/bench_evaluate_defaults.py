"""``kinexplore evaluate`` with its defaults, on a fresh clone: how long the main job takes.

Run: python benchmarks/bench_evaluate_defaults.py [--repeats 2] [-- EXTRA EVALUATE ARGS]

The committed tree (``git clone`` of this checkout's HEAD into a temporary folder) runs
``python -m kinexplore.cli evaluate --no-progress`` there, with the Python running this script
and nothing but the clone on its path for kinexplore; ``--repeats`` times, one after the other.
Each run records its wall time, the CPU time of the command and its worker processes, the load
average before and after (the machine is shared), the episodes per agent and environment in the
printed table and the table itself.  Goal: a table of >= 20 episodes per agent and environment
in <= 3 minutes on 2 cores.  Record: ``benchmarks/results/evaluate_defaults.{json,txt}``.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import save, stamp, stamp_line

ROOT = Path(__file__).resolve().parents[1]
GOAL_S = 180.0
"""The most the default run may take (s) on 2 cores."""
GOAL_EPISODES = 20
"""The fewest episodes per agent and environment the default table must show."""


def table_counts(table: str) -> list[int]:
    """The ``n`` column of the printed table (the lines between the rule and the legend)."""
    lines = table.splitlines()
    start = next(i for i, line in enumerate(lines) if set(line) == {"-"}) + 1
    counts = []
    for line in lines[start:]:
        fields = line.split()
        if len(fields) < 3 or not fields[2].isdigit():
            break
        counts.append(int(fields[2]))
    return counts


def run_once(clone: Path, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "kinexplore.cli", "evaluate", "--no-progress", *extra]
    env = {**os.environ, "PYTHONPATH": str(clone.parent)}
    load_before = os.getloadavg()
    cpu_before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=clone.parent, env=env, capture_output=True, text=True,
                          check=False)
    wall = time.perf_counter() - start
    cpu_after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu_after.ru_utime - cpu_before.ru_utime) + (cpu_after.ru_stime - cpu_before.ru_stime)
    counts = table_counts(proc.stdout) if proc.returncode == 0 else []
    return {"command": ["python", *cmd[1:]], "returncode": proc.returncode,
            "wall_s": round(wall, 1), "cpu_s": round(cpu, 1),
            "load_before": [round(x, 2) for x in load_before],
            "load_after": [round(x, 2) for x in os.getloadavg()],
            "rows": len(counts), "min_episodes": min(counts, default=0),
            "stderr": proc.stderr.strip().splitlines()[-5:], "table": proc.stdout}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("extra", nargs="*", help="more arguments of kinexplore evaluate")
    args = parser.parse_args()
    record = stamp()
    with tempfile.TemporaryDirectory() as folder:
        clone = Path(folder) / "kinexplore"
        subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True)
        subprocess.run(["git", "-C", str(clone), "checkout", "--quiet", record["commit"]],
                       check=True)
        runs = [run_once(clone, args.extra) for _ in range(args.repeats)]
    ok = all(r["returncode"] == 0 and r["wall_s"] <= GOAL_S
             and r["min_episodes"] >= GOAL_EPISODES for r in runs)
    lines = ["kinexplore evaluate with its defaults on a fresh clone " + " ".join(args.extra),
             stamp_line(record), ""]
    for i, r in enumerate(runs, 1):
        lines.append(f"run {i}: exit {r['returncode']}, {r['wall_s']:.1f} s wall, "
                     f"{r['cpu_s']:.1f} s CPU, {r['rows']} rows of >= {r['min_episodes']} "
                     f"episodes; load average (1, 5, 15 min) before {r['load_before']}, "
                     f"after {r['load_after']}")
    lines += [f"goal (>= {GOAL_EPISODES} episodes per row in <= {GOAL_S:.0f} s): "
              f"{'met' if ok else 'NOT met'}", "", "table of run 1:", runs[0]["table"].rstrip()]
    save("evaluate_defaults", {"stamp": record, "goal_s": GOAL_S,
                               "goal_episodes": GOAL_EPISODES, "runs": runs, "goal_met": ok},
         "\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
