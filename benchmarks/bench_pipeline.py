"""Every scripted agent and random exploration on one split's seeds: success against budget.

Run: python benchmarks/bench_pipeline.py [--env kinexplore/Linkage-v0] [--episodes 100]
     [--seed 1000] [--agent NAME ...] [--name pipeline] [--workers N]

Each agent (any name ``kinexplore evaluate --agent`` takes, ``+shield`` included) plays the
same seeds (seed, seed+1, ...) through the evaluation harness; an episode ends at the
identifier's confident identification, and the record gives, per agent, the success rate, the
median steps to success (a failure counting as the 500-step budget), damage and false
identifications, each with its 95 % interval, the paired per-seed comparisons with their sign
tests, and the success-against-budget figure.  It also checks the identifier's calibration: at
each identification with the right structure, the share of constants within 1, 2 and 3
reported standard deviations of the truth.  The record goes to benchmarks/results/<name>/,
stamped with the commit, date and versions that produced it and the seeds' split (development
below 1,000,000, test from it: final records only, each taken once).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from common import RESULTS, seed_split, stamp, stamp_line

from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.summary import format_table, plot_success
from kinexplore.agents.names import resolve_agents
from kinexplore.cli.evaluate import write_outputs

CALIBRATION_SIGMAS = (1, 2, 3)
"""A constant is counted within k reported std of the truth for each k here (a calibrated
Gaussian estimate: 68.3 %, 95.4 % and 99.7 %)."""


def calibration(episodes) -> dict:
    """Share of constants within each of ``CALIBRATION_SIGMAS`` reported std at
    identifications with the right structure, and the median |error| / std."""
    z = []
    for e in episodes:
        if e.identified_step is None or e.found_structure != e.true_structure:
            continue
        for name, err in e.param_errors.items():
            std = e.param_std.get(name, np.inf)
            z.append(err / std if std > 0 else np.inf)
    z = np.array(z)
    shares = {f"within_{k}_std": float(np.mean(z <= k)) if len(z) else float("nan")
              for k in CALIBRATION_SIGMAS}
    return {"constants": int(len(z)), **shares,
            "median_abs_z": float(np.median(z)) if len(z) else float("nan")}


def within_text(calib: dict) -> str:
    """:func:`calibration`'s shares as text: ``"77.6% within 1, 97.0% within 2, ..."``."""
    return ", ".join(f"{calib[f'within_{k}_std']:.1%} within {k}" for k in CALIBRATION_SIGMAS)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--agent", action="append",
                        help="a scripted agent or shipped policy (default: every scripted agent)")
    parser.add_argument("--name", default="pipeline", help="record folder under results/")
    parser.add_argument("--workers", type=int, default=1,
                        help="local worker processes (the same episodes as serial)")
    args = parser.parse_args()
    agents = resolve_agents(args.agent)  # scripted agents and shipped policies by name
    print(record(agents, args, "benchmarks/bench_pipeline.py"))
    return 0


def record(agents: dict, args: argparse.Namespace, script: str) -> str:
    """Play ``agents`` on ``args.env`` for ``args.episodes`` seeds from ``args.seed`` and write
    the record to results/``args.name``/; return its table."""
    t0 = time.perf_counter()
    episodes, summary = evaluate(agents, [args.env], args.episodes, args.seed,
                                 workers=args.workers)
    elapsed = time.perf_counter() - t0
    calib = calibration(episodes)
    seeds = range(args.seed, args.seed + args.episodes)
    where = stamp()
    record = {**where, "split": seed_split(seeds),
              "command": " ".join(["python", script, *sys.argv[1:]]),
              "wall_time_s": elapsed}
    out = RESULTS / args.name
    payload = {"stamp": record, "episodes": [e.public() for e in episodes],
               "summary": summary, "calibration": calib}
    write_outputs(out, episodes, payload)
    plot_success(episodes, out / "success.png",
                 title=f"{args.env}, {record['split']} seeds {seeds[0]}-{seeds[-1]}, "
                       f"commit {record['commit'][:7]}")
    within = within_text(calib)
    text = "\n".join([
        f"{args.env}: {args.episodes} {record['split']} seeds from {args.seed} "
        f"({elapsed / 60:.1f} min)", stamp_line(where),
        "", format_table(summary), "",
        f"calibration at identifications with the right structure, of {calib['constants']} "
        f"constants: {within} reported std (median |error| / std {calib['median_abs_z']:.2f})",
    ])
    (out / "table.txt").write_text(text + "\n")
    (out / "stamp.json").write_text(json.dumps(record, indent=2) + "\n")
    return text


if __name__ == "__main__":
    sys.exit(main())
