"""The friction tiers under the old judge and the new, seed by seed: what became of each claim.

Run: python benchmarks/bench_judge.py   (after bench_limit.py's parts of the v1 tiers)

``LinkageFriction-v1`` and ``LinkageHard-v1`` are their v0 tiers with the judge that needs
evidence (kinexplore.identification.online.evidence): the same objects and physics on the same
seeds, so every agent's v1 episode pairs with its v0 episode.  The v0 episodes are the final
records as they were committed (read from the history at :data:`OLD_COMMIT`, the last commit
that held them); the v1 episodes are the final records under ``results/limit/<id>/``.  Per
agent: successes and false identifications under each judge with 95 % intervals, the outcome
transitions (what each v0 false claim became: a success, an honest budget run, or damage),
and the paired change in success (episodes gained and lost, with the sign test's p).  Record:
benchmarks/results/judge.txt/.json, stamped.
"""

from __future__ import annotations

import json
import subprocess
from collections import Counter
from pathlib import Path

from bench_limit import part_stamp_line
from common import RESULTS, save

from kinexplore.agents.evaluation.summary import sign_test, wilson_interval

OLD_COMMIT = "59ee8d4"
"""The last commit whose final records are the v0 tiers'."""
PAIRS = (("kinexplore/LinkageFriction-v0", "kinexplore/LinkageFriction-v1"),
         ("kinexplore/LinkageHard-v0", "kinexplore/LinkageHard-v1"))
PARTS = ("base", "info-gain", "oracle")
ROOT = Path(__file__).resolve().parents[1]


def outcome(e: dict) -> str:
    if e["success"]:
        return "success"
    if e["false_identification"]:
        return "false"
    return "damaged" if e["damaged"] else "unidentified"


def old_episodes(env_id: str) -> list[dict]:
    name = env_id.split("/")[-1]
    out = []
    for part in PARTS:
        text = subprocess.run(["git", "show", f"{OLD_COMMIT}:benchmarks/results/limit/{name}/"
                               f"{part}.json"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout
        out += json.loads(text)["episodes"]
    return out


def new_episodes(env_id: str) -> tuple[list[dict], list[dict]]:
    folder = RESULTS / "limit" / env_id.split("/")[-1]
    episodes, stamps = [], []
    for part in PARTS:
        data = json.loads((folder / f"{part}.json").read_text())
        episodes += data["episodes"]
        stamps.append(data["stamp"])
    return episodes, stamps


def rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:5.1f}% [{100 * lo:.0f},{100 * hi:.0f}]"


def main() -> None:
    lines, payload = [], {"old_commit": OLD_COMMIT, "envs": {}}
    for old_id, new_id in PAIRS:
        old = {(e["agent"], e["seed"]): e for e in old_episodes(old_id)}
        new, stamps = new_episodes(new_id)
        lines += [f"{old_id} (records at {OLD_COMMIT}) -> {new_id}",
                  *(f"  v1 part: {part_stamp_line(s)}" for s in stamps),
                  f"{'agent':20}{'n':>5}  {'success v0':>17}  {'success v1':>17}  "
                  f"{'false v0':>16}  {'false v1':>16}  {'gained':>6} {'lost':>5} {'p':>8}"]
        rows = {}
        for agent in dict.fromkeys(e["agent"] for e in new):
            pairs = [(old[(agent, e["seed"])], e) for e in new
                     if e["agent"] == agent and (agent, e["seed"]) in old]
            n = len(pairs)
            s0 = sum(a["success"] for a, _ in pairs)
            s1 = sum(b["success"] for _, b in pairs)
            f0 = sum(a["false_identification"] for a, _ in pairs)
            f1 = sum(b["false_identification"] for _, b in pairs)
            gained = sum(b["success"] and not a["success"] for a, b in pairs)
            lost = sum(a["success"] and not b["success"] for a, b in pairs)
            moves = Counter(f"{outcome(a)}->{outcome(b)}" for a, b in pairs
                            if outcome(a) != outcome(b))
            p = sign_test(gained, lost)
            rows[agent] = {"n": n, "success_v0": s0, "success_v1": s1, "false_v0": f0,
                           "false_v1": f1, "gained": gained, "lost": lost, "p": p,
                           "transitions": dict(moves)}
            lines.append(f"{agent:20}{n:>5}  {rate(s0, n):>17}  {rate(s1, n):>17}  "
                         f"{rate(f0, n):>16}  {rate(f1, n):>16}  {gained:>6} {lost:>5} "
                         f"{p:>8.2g}")
        lines.append("  transitions (v0 outcome -> v1 outcome):")
        lines += [f"    {agent}: " + ", ".join(f"{k} {v}" for k, v in
                                               Counter(row["transitions"]).most_common())
                  for agent, row in rows.items() if row["transitions"]]
        lines.append("")
        payload["envs"][new_id] = rows
    save("judge", payload, "\n".join(lines))


if __name__ == "__main__":
    main()
