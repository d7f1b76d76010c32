"""The information bound of every test seed of every id with final records, beside the agents.

Run: python benchmarks/bench_bound.py [--episodes 200]
     python benchmarks/bench_bound.py --report   (the report again from the recorded bounds and
                                                  the limit records as they are now)

For every environment with records under ``results/limit/`` and each test seed from
:data:`~kinexplore.constants.TEST_SEEDS_FROM`, the fewest steps any agent needs before the
identifier can claim (:func:`~kinexplore.agents.evaluation.bound.episode_bound`).  The report
gives per id the bound's median and quartiles, the share of seeds whose bound exceeds the
budget, the tightest successful episode against its seed's bound, and every agent's median
steps over the bound (successful episodes) beside its gap to the oracle.  Record:
``results/bound/bound.json`` and ``.txt``.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np
from bench_limit import folder, load_parts
from common import RESULTS, seed_split, stamp, stamp_line
from tqdm import tqdm

from kinexplore.agents.evaluation.bound import episode_bound
from kinexplore.agents.evaluation.gap import ALL_STRUCTURES, gap_to_limit
from kinexplore.constants import RECORD_EPISODES, TEST_SEEDS_FROM
from kinexplore.envs.linkage_env import linkage_env_of

RECORD = RESULTS / "bound" / "bound"
"""The record's path without its suffix."""


def limit_ids() -> list[str]:
    """Every environment id with final records (``results/limit/<name>/``)."""
    root = RESULTS / "limit"
    return [f"kinexplore/{p.name}" for p in sorted(root.iterdir()) if p.is_dir()]


def bound_seeds(env_id: str, seeds: range) -> dict:
    """The bound of each seed of ``env_id``, with the id's budget."""
    env = gym.make(env_id)
    base = linkage_env_of(env)
    rows = []
    for seed in tqdm(seeds, desc=env_id.split("/")[-1], leave=False, disable=None):
        env.reset(seed=seed)
        b = episode_bound(base)
        rows.append({"seed": seed, "structure": b.structure, "steps": b.steps,
                     "constant_steps": b.constant_steps})
    budget = env.spec.max_episode_steps if env.spec else None
    env.close()
    return {"budget": budget, "seeds": rows}


def report(env_id: str, entry: dict) -> tuple[dict, list[str]]:
    """The id's figures (bound distribution, share over budget, tightest episode, each agent's
    steps over the bound beside its gap to the oracle) and their lines of text."""
    bound = {r["seed"]: r["steps"] for r in entry["seeds"]}
    budget = entry["budget"]
    finite = np.array([b if b is not None else np.inf for b in bound.values()], dtype=float)
    over = float(np.mean(finite > budget))
    q1, median, q3 = (float(v) for v in np.percentile(finite, [25, 50, 75]))
    episodes, _ = load_parts(folder(env_id, development=False))
    gaps = {g.agent: g for g in gap_to_limit(episodes, seed=0) if g.structure == ALL_STRUCTURES}
    lines = [f"{env_id}: {len(bound)} seeds, budget {budget}; bound median {median:g} "
             f"[quartiles {q1:g}, {q3:g}], {over:.1%} of seeds over the budget"]
    agents, tightest = [], None
    for agent in dict.fromkeys(e.agent for e in episodes):
        ratios = [(e.identified_step / bound[e.seed], e) for e in episodes
                  if e.agent == agent and e.success and e.seed in bound]
        if not ratios:
            continue
        low = min(ratios, key=lambda r: r[0])
        if tightest is None or low[0] < tightest[0]:
            tightest = low
        gap = gaps.get(agent)
        agents.append({"agent": agent, "solved": len(ratios),
                       "median_over_bound": float(np.median([r for r, _ in ratios])),
                       "gap_to_oracle": (gap.ratio if gap is not None
                                         and np.isfinite(gap.ratio) else None)})
    width = max([len(a["agent"]) for a in agents] + [5])
    lines.append(f"  {'agent':<{width}} {'solved':>6} {'steps/bound':>11} {'gap':>6}")
    for a in agents:
        gap = "-" if a["gap_to_oracle"] is None else f"{a['gap_to_oracle']:.2f}x"
        lines.append(f"  {a['agent']:<{width}} {a['solved']:>6} "
                     f"{a['median_over_bound']:>10.2f}x {gap:>6}")
    tight = None
    if tightest is not None:
        ratio, e = tightest
        tight = {"agent": e.agent, "seed": e.seed, "steps": e.identified_step,
                 "bound": bound[e.seed], "ratio": ratio}
        lines.append(f"  tightest: {e.agent} on seed {e.seed} ({e.true_structure or 'rigid'}) "
                     f"in {e.identified_step} steps against a bound of {bound[e.seed]} "
                     f"({ratio:.2f}x)")
    figures = {"median": median, "quartiles": [q1, q3], "over_budget": over,
               "agents": agents, "tightest": tight}
    return figures, lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=RECORD_EPISODES)
    parser.add_argument("--report", action="store_true",
                        help="keep the recorded bounds; report them against today's records")
    args = parser.parse_args()
    seeds = range(TEST_SEEDS_FROM, TEST_SEEDS_FROM + args.episodes)
    extra: dict = {}
    if args.report:  # the bounds and their stamp as recorded, the report of now
        saved = json.loads(RECORD.with_suffix(".json").read_text())
        record, ids = saved["stamp"], saved["ids"]
        extra["report_stamp"] = stamp("gymnasium", "pymunk")
    else:
        record = {**stamp("gymnasium", "pymunk"), "split": seed_split(seeds)}
        ids = {env_id: bound_seeds(env_id, seeds) for env_id in limit_ids()}
    lines = []
    for env_id, entry in ids.items():
        entry["report"], text = report(env_id, entry)
        lines += [*text, ""]
    heading = [stamp_line(record)]
    if extra:
        heading.append(f"report: {stamp_line(extra['report_stamp'])}")
    text = "\n".join([*heading, *lines]).rstrip()
    RECORD.parent.mkdir(exist_ok=True)
    RECORD.with_suffix(".json").write_text(
        json.dumps({"stamp": record, **extra, "ids": ids}, indent=1) + "\n")
    RECORD.with_suffix(".txt").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
