"""Every agent against the measured limit: the final records, on the test split.

Plays agents through the evaluation harness on one environment, in parts (a part is a set of
agents on the same seeds, stamped with the commit it was played on), and reports an
environment from all its parts: the summary table with 95 % intervals, the paired sign tests
(each agent against ``random``, a shielded one against ``random+shield``, plus the contrasts
of :data:`CONTRASTS`), the gap of every agent to the privileged ``oracle`` per true structure
(:func:`~kinexplore.agents.evaluation.gap.gap_to_limit`), the calibration of the reported std,
and the success-against-budget figure with the oracle's line.  ``--overall`` pools every
reported environment's test-split episodes for the false-identification rate and the
calibration across them.

    python benchmarks/bench_limit.py --env kinexplore/Linkage-v0 --part base --workers 2
    python benchmarks/bench_limit.py --env kinexplore/Linkage-v0 --part oracle --agent oracle
    python benchmarks/bench_limit.py --env kinexplore/Linkage-v0 --report
    python benchmarks/bench_limit.py --overall

Records: ``benchmarks/results/limit/<env>/<part>.json`` (the episodes), ``table.txt``,
``summary.json`` and ``success.png`` per environment, ``limit/overall.txt`` and ``.json``.
The test split (seeds from :data:`~kinexplore.constants.TEST_SEEDS_FROM`) is for these final
records only; a part on other seeds is refused unless ``--development`` is given, and then it
is written under ``limit-dev/``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from bench_pipeline import calibration
from common import RESULTS, seed_split, stamp, stamp_line

from kinexplore.agents.evaluation.episode import Episode
from kinexplore.agents.evaluation.gap import ORACLE, format_gaps, gap_to_limit
from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.summary import (
    compare,
    format_table,
    plot_success,
    summarize,
    wilson_interval,
)
from kinexplore.agents.names import resolve_agents
from kinexplore.constants import TEST_SEEDS_FROM

BASE_AGENTS = ("random", "random+shield", "paper-pipeline", "paper-circle", "paper-line",
               "info-seeking", "mobility-search", "ppo-linkage", "ppo-linkage+shield")
"""The agents of the ``base`` part: every scripted agent but info-gain, random behind the
shield, and the shipped policy with and without it."""

CONTRASTS = (("info-gain", "random+shield"), ("info-gain", "ppo-linkage+shield"),
             ("ppo-linkage+shield", "random+shield"), ("info-gain", "info-seeking"),
             ("info-gain", "paper-pipeline"))
"""Paired sign tests reported beside each agent's against its reference: the claims of the
info-gain explorer (issue 24) and of the shipped policy behind the shield."""

PLAY_KEYS = ("command", "wall_time_s")
"""What a part's stamp holds beside :func:`common.stamp`'s keys."""

EPISODES = 200
"""Seeds per agent and environment of a final record."""


def folder(env_id: str, development: bool) -> Path:
    return RESULTS / ("limit-dev" if development else "limit") / env_id.split("/")[-1]


def play(args: argparse.Namespace) -> None:
    seeds = range(args.seed, args.seed + args.episodes)
    split = seed_split(seeds)
    if split != "test" and not args.development:
        sys.exit(f"seeds {seeds[0]}..{seeds[-1]} are not the test split (from "
                 f"{TEST_SEEDS_FROM}); pass --development to play them under limit-dev/")
    agents = resolve_agents(list(args.agent or BASE_AGENTS))
    t0 = time.perf_counter()
    episodes, _ = evaluate(agents, [args.env], args.episodes, args.seed, workers=args.workers)
    record = {**stamp("gymnasium", "pymunk", "stable_baselines3"), "split": split,
              "command": " ".join(["python", "benchmarks/bench_limit.py", *sys.argv[1:]]),
              "wall_time_s": time.perf_counter() - t0}
    out = folder(args.env, args.development)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{args.part}.json").write_text(json.dumps(
        {"stamp": record, "episodes": [e.public() for e in episodes]}, indent=1) + "\n")
    print(f"{args.env}: part {args.part!r}, {len(episodes)} episodes of {', '.join(agents)} "
          f"in {record['wall_time_s'] / 60:.1f} min -> {out / (args.part + '.json')}")


def load_parts(out: Path) -> tuple[list[Episode], dict[str, dict]]:
    """Every part's episodes under ``out`` (a later part replaces an agent's episodes of an
    earlier one) and each part's stamp by part name."""
    by_agent: dict[str, list[Episode]] = {}
    stamps: dict[str, dict] = {}
    for path in sorted(out.glob("*.json")):
        if path.name == "summary.json":
            continue
        data = json.loads(path.read_text())
        stamps[path.stem] = data["stamp"]
        for agent in {d["agent"] for d in data["episodes"]}:
            by_agent[agent] = [Episode(**d) for d in data["episodes"] if d["agent"] == agent]
    return [e for eps in by_agent.values() for e in eps], stamps


def report(env_id: str, development: bool) -> None:
    out = folder(env_id, development)
    episodes, stamps = load_parts(out)
    if not episodes:
        sys.exit(f"no parts under {out}")
    summary = summarize(episodes)
    agents = {e.agent for e in episodes}
    contrasts = [row for a, b in CONTRASTS if a in agents and b in agents
                 for row in compare(episodes, a, b)]
    gaps = gap_to_limit(episodes, seed=0) if ORACLE in agents else []
    calib = calibration([e for e in episodes if not e.privileged])
    seeds = sorted({e.seed for e in episodes})
    lines = [f"{env_id}: {len(seeds)} {seed_split(seeds)} seeds {seeds[0]}..{seeds[-1]}, "
             f"{len(episodes)} episodes",
             *(f"part {name} ({s['wall_time_s'] / 60:.1f} min): "
               f"{stamp_line({k: v for k, v in s.items() if k not in PLAY_KEYS})}"
               for name, s in stamps.items()),
             "", format_table(summary)]
    if contrasts:
        lines += ["", "contrasts (paired, steps to success; a failure counts as the budget):"]
        lines += [f"  {c['agent']} vs {c['versus']}: {c['wins']} wins, {c['losses']} losses, "
                  f"{c['ties']} ties of {c['seeds']} seeds, sign test p = {c['sign_test_p']:.2g}"
                  for c in contrasts]
    if gaps:
        lines += ["", "gap to the limit (median steps over the oracle's on the seeds both "
                  "solve, paired bootstrap):", format_gaps(gaps)]
    within = ", ".join(f"{calib[f'within_{k}_std']:.1%} within {k}" for k in (1, 2, 3))
    lines += ["", f"calibration (non-privileged agents, identifications with the right "
              f"structure, {calib['constants']} constants): {within} reported std"]
    text = "\n".join(lines)
    (out / "table.txt").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(
        {"stamps": stamps, "rows": summary["rows"], "paired": summary["paired"],
         "contrasts": contrasts, "gaps": [g.__dict__ for g in gaps], "calibration": calib},
        indent=1, default=float) + "\n")
    plot_success(episodes, out / "success.png",
                 title=f"{env_id}, {seed_split(seeds)} seeds {seeds[0]}-{seeds[-1]}")
    print(text)


def overall(development: bool) -> None:
    """The false identifications and the calibration over every reported environment."""
    root = RESULTS / ("limit-dev" if development else "limit")
    episodes: list[Episode] = []
    stamps: dict[str, dict] = {}
    for out in sorted(p for p in root.iterdir() if p.is_dir()):
        eps, parts = load_parts(out)
        episodes += [e for e in eps if not e.privileged]
        stamps.update({f"{out.name}/{k}": v for k, v in parts.items()})
    false_ids = sum(e.false_identification for e in episodes)
    confident = sum(e.identified_step is not None for e in episodes)
    lo, hi = wilson_interval(false_ids, len(episodes))
    clo, chi = wilson_interval(false_ids, max(confident, 1))
    calib = calibration(episodes)
    envs = sorted({e.env.split("/")[-1] for e in episodes})
    text = "\n".join([
        f"every non-privileged agent on {', '.join(envs)}: {len(episodes)} episodes, "
        f"{confident} confident identifications",
        f"false identifications: {false_ids} ({false_ids / len(episodes):.2%} of episodes, 95 % "
        f"[{lo:.2%}, {hi:.2%}]; {false_ids / max(confident, 1):.2%} of confident "
        f"identifications, [{clo:.2%}, {chi:.2%}])",
        f"calibration at identifications with the right structure ({calib['constants']} "
        f"constants): " + ", ".join(f"{calib[f'within_{k}_std']:.1%} within {k}"
                                    for k in (1, 2, 3)) + " reported std",
    ])
    (root / "overall.txt").write_text(text + "\n")
    (root / "overall.json").write_text(json.dumps(
        {"stamps": stamps, "episodes": len(episodes), "confident": confident,
         "false_identifications": false_ids, "interval": [lo, hi],
         "interval_of_confident": [clo, chi], "calibration": calib}, indent=1) + "\n")
    print(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", action="append", help="environment id (repeatable)")
    parser.add_argument("--part", default="base", help="the part's name (its file's stem)")
    parser.add_argument("--agent", action="append",
                        help=f"an agent name (repeatable; default: {', '.join(BASE_AGENTS)})")
    parser.add_argument("--episodes", type=int, default=EPISODES)
    parser.add_argument("--seed", type=int, default=TEST_SEEDS_FROM)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--development", action="store_true",
                        help="development seeds, recorded under limit-dev/")
    parser.add_argument("--report", action="store_true", help="report the envs from their parts")
    parser.add_argument("--overall", action="store_true",
                        help="false identifications and calibration over every env reported")
    args = parser.parse_args()
    if args.overall:
        overall(args.development)
        return
    if not args.env:
        parser.error("--env is required")
    for env_id in args.env:
        if args.report:
            report(env_id, args.development)
        else:
            play(argparse.Namespace(**{**vars(args), "env": env_id}))


if __name__ == "__main__":
    main()
