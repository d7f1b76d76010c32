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
from collections import Counter
from pathlib import Path

from bench_pipeline import calibration, within_text
from common import RESULTS, seed_split, stamp, stamp_line

from kinexplore.agents.evaluation.episode import Episode
from kinexplore.agents.evaluation.gap import ORACLE, format_gaps, gap_to_limit
from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.agents.evaluation.summary import (
    PRIVILEGED_MARK,
    column_width,
    compare,
    format_table,
    plot_success,
    summarize,
    wilson_interval,
)
from kinexplore.agents.names import resolve_agents
from kinexplore.constants import RECORD_EPISODES, TEST_SEEDS_FROM
from kinexplore.envs.registration import ENV_IDS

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

EPISODES = RECORD_EPISODES
"""Seeds per agent and environment of a final record."""


def part_stamp_line(stamp: dict) -> str:
    """One line of text for a part's stamp (its :data:`PLAY_KEYS` left out)."""
    return stamp_line({k: v for k, v in stamp.items() if k not in PLAY_KEYS})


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
        for agent in dict.fromkeys(d["agent"] for d in data["episodes"]):  # in play order
            by_agent[agent] = [Episode(**d) for d in data["episodes"] if d["agent"] == agent]
    return [e for eps in by_agent.values() for e in eps], stamps


def failures(episodes: list[Episode]) -> list[str]:
    """Where each agent fails: its false identifications by true and claimed structure
    (``rigid`` for the structure without joints), its damaged and unidentified episodes by true
    structure, and its own calibration within 2 and 3 reported std."""
    def name(structure: str | None) -> str:
        return structure or "rigid"

    lines = []
    for agent in dict.fromkeys(e.agent for e in episodes):
        mine = [e for e in episodes if e.agent == agent]
        kinds = {
            "false": Counter(f"{name(e.true_structure)}->{name(e.found_structure)}"
                             for e in mine if e.false_identification),
            "damaged": Counter(name(e.true_structure) for e in mine if e.damaged),
            "unidentified": Counter(name(e.true_structure) for e in mine
                                    if e.identified_step is None and not e.damaged),
        }
        calib = calibration(mine)
        parts = [f"{kind} {sum(c.values())} ({', '.join(f'{k} {v}' for k, v in c.most_common())})"
                 for kind, c in kinds.items() if c]
        lines.append(f"  {agent}{' *' if mine[0].privileged else ''}: "
                     + ("; ".join(parts) or "no failure")
                     + f"; calibration ({calib['constants']} constants) {within_text(calib)} std")
    return lines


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
             *(f"part {name} ({s['wall_time_s'] / 60:.1f} min): {part_stamp_line(s)}"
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
    within = within_text(calib)
    lines += ["", f"calibration (non-privileged agents, identifications with the right "
              f"structure, {calib['constants']} constants): {within} reported std"]
    lines += ["", "failures by true structure (false: true->claimed; unidentified: the budget "
              "or a physics failure), and each agent's calibration:", *failures(episodes)]
    text = "\n".join(lines)
    (out / "table.txt").write_text(text + "\n")
    (out / "summary.json").write_text(json.dumps(
        {"stamps": stamps, "rows": summary["rows"], "paired": summary["paired"],
         "contrasts": contrasts, "gaps": [g.__dict__ for g in gaps], "calibration": calib},
        indent=1, default=float) + "\n")
    plot_success(episodes, out / "success.png",
                 title=f"{env_id}, {seed_split(seeds)} seeds {seeds[0]}-{seeds[-1]}")
    print(text)


HEADROOM_POINTS = 0.10
"""Headroom on a tier (issue 23): the best non-privileged agent's success at least this far
below the oracle's, or its median steps at least :data:`HEADROOM_RATIO` times the oracle's,
with 95 % intervals that do not overlap."""
HEADROOM_RATIO = 1.5
REFERENCE = "random+shield"
"""The like-for-like peer of every shielded agent, shown beside the best in the headline."""
HEADLINE_WIDTH = 24
"""Fewest characters of the headline's label column (``best: AGENT``, the oracle,
:data:`REFERENCE`): ``best: `` and an 18-character agent name."""


def best_agent(rows: list[dict]) -> dict:
    """The best non-privileged row: the fewest median steps to success (a failure counts as
    the budget, so the median also reads success), then the highest success."""
    return min((r for r in rows if not r["privileged"]),
               key=lambda r: (r["median_steps_to_success"], -r["success_rate"]))


def has_headroom(oracle: dict, row: dict) -> bool:
    """Whether ``row`` is :data:`HEADROOM_POINTS` below the ``oracle`` row's success or
    :data:`HEADROOM_RATIO` times its median steps, with 95 % intervals that do not overlap."""
    points = (oracle["success_rate"] - row["success_rate"] >= HEADROOM_POINTS
              and row["success_ci"][1] < oracle["success_ci"][0])
    ratio = row["median_steps_to_success"] / oracle["median_steps_to_success"]
    return points or (ratio >= HEADROOM_RATIO
                      and row["median_steps_ci"][0] > oracle["median_steps_ci"][1])


def headroom(oracle: dict, rows: list[dict]) -> str:
    """The tier's headroom: held if every non-privileged agent leaves it (:func:`has_headroom`),
    else the agents that do not."""
    short = [r["agent"] for r in rows if not r["privileged"] and not has_headroom(oracle, r)]
    return "headroom" if not short else "no headroom against " + ", ".join(sorted(short))


def headline(rows: list[dict]) -> str:
    """One line per environment: the oracle, the best non-privileged agent, random+shield."""
    def cell(r: dict) -> str:
        lo, hi = r["success_ci"]
        slo, shi = r["median_steps_ci"]
        return (f"{r['success_rate']:.1%} [{lo:.0%}, {hi:.0%}], {r['median_steps_to_success']:g} "
                f"[{slo:g}, {shi:g}] steps, {r['damage_rate']:.1%} damaged")

    lines = []
    for env in sorted({r["env"] for r in rows}):
        here = [r for r in rows if r["env"] == env]
        oracle = next((r for r in here if r["agent"] == ORACLE), None)
        best = best_agent(here)
        ratio = (f"{best['median_steps_to_success'] / oracle['median_steps_to_success']:.2f}x "
                 f"the oracle's steps; {headroom(oracle, here)}" if oracle is not None else "")
        rows_here = ([(f"{ORACLE}{PRIVILEGED_MARK}", oracle, "")] if oracle is not None else [])
        rows_here.append((f"best: {best['agent']}", best, f"  ({ratio})" if ratio else ""))
        rows_here += [(REFERENCE, r, "") for r in here if r["agent"] == REFERENCE]
        width = column_width((label for label, _, _ in rows_here), HEADLINE_WIDTH)
        lines.append(f"{env}:")
        lines += [f"  {label:<{width}} {cell(r)}{note}" for label, r, note in rows_here]
    return "\n".join(lines)


def pooled(episodes: list[Episode]) -> tuple[dict, list[str]]:
    """False identifications (rate of the episodes and of the confident identifications, with
    Wilson intervals) and calibration over ``episodes``: the JSON entry and the text lines."""
    false_ids = sum(e.false_identification for e in episodes)
    confident = sum(e.identified_step is not None for e in episodes)
    lo, hi = wilson_interval(false_ids, max(len(episodes), 1))
    clo, chi = wilson_interval(false_ids, max(confident, 1))
    calib = calibration(episodes)
    envs = sorted({e.env.split("/")[-1] for e in episodes})
    lines = [
        f"  {', '.join(envs)}: {len(episodes)} episodes, {confident} confident identifications",
        f"  false identifications: {false_ids} ({false_ids / max(len(episodes), 1):.2%} of "
        f"episodes, 95 % [{lo:.2%}, {hi:.2%}]; {false_ids / max(confident, 1):.2%} of confident "
        f"identifications, [{clo:.2%}, {chi:.2%}])",
        f"  calibration at identifications with the right structure ({calib['constants']} "
        f"constants): {within_text(calib)} reported std",
    ]
    entry = {"envs": envs, "episodes": len(episodes), "confident": confident,
             "false_identifications": false_ids, "interval": [lo, hi],
             "interval_of_confident": [clo, chi], "calibration": calib}
    return entry, lines


def overall(development: bool) -> None:
    """The headline per environment (the oracle, the best non-privileged agent and
    random+shield), and the false identifications and the calibration of the non-privileged
    agents pooled over the three base ids (:data:`~kinexplore.envs.registration.ENV_IDS`) and
    over every reported environment, and of the oracle apart."""
    root = RESULTS / ("limit-dev" if development else "limit")
    episodes: list[Episode] = []
    privileged: list[Episode] = []
    stamps: dict[str, dict] = {}
    rows: list[dict] = []
    for out in sorted(p for p in root.iterdir() if p.is_dir()):
        eps, parts = load_parts(out)
        episodes += [e for e in eps if not e.privileged]
        privileged += [e for e in eps if e.privileged]
        rows += summarize(eps)["rows"]
        stamps.update({f"{out.name}/{k}": v for k, v in parts.items()})
    everyone = "every non-privileged agent"
    groups = (("base ids", everyone, [e for e in episodes if e.env in ENV_IDS]),
              ("every environment", everyone, episodes),
              ("the oracle apart", "the oracle", privileged))
    entries: dict[str, dict] = {}
    lines = ["headline (success with 95 % interval, median steps to success with its interval, "
             "damage; * privileged):", headline(rows)]
    for label, who, group in groups:
        if group:
            entries[label], text = pooled(group)
            lines += ["", f"{label}, {who}:", *text]
    text = "\n".join(lines)
    (root / "overall.txt").write_text(text + "\n")
    (root / "overall.json").write_text(json.dumps(
        {"stamps": stamps, **entries, "rows": rows}, indent=1, default=float) + "\n")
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
