"""The leaderboard's first entries: every shipped agent and the oracle, from the final records.

Writes ``leaderboard/<agent>/submission.json`` for every agent of the test-split records under
``benchmarks/results/limit/<env>/<part>.json`` (bench_limit.py): the submission's records are
those files themselves (no episode is copied), its stamp their commit and versions, its agent
the shipped name.  Then verify each (``kinexplore leaderboard verify leaderboard/<agent>
--sample 3``), which replays a sample and writes its ``verification.json``; the docs'
leaderboard page is built from the verified folders.

    python benchmarks/leaderboard_entries.py
    for d in leaderboard/*/; do kinexplore leaderboard verify "$d" --sample 3; done
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from kinexplore import __version__
from kinexplore.agents.evaluation.submission import FORMAT, SUBMISSION_FILE, agent_hash
from kinexplore.agents.records import dump_json

ROOT = Path(__file__).resolve().parents[1]
LIMIT = ROOT / "benchmarks" / "results" / "limit"
BOARD = ROOT / "leaderboard"
STAMP_KEYS = ("commit", "gymnasium", "pymunk", "split")
"""What an entry's stamp takes from its records' (besides the package's version and the date
of its last record)."""


def main() -> None:
    by_agent: dict[str, dict] = {}
    for part in sorted(LIMIT.glob("*/*.json")):
        if part.name == "summary.json":
            continue
        data = json.loads(part.read_text())
        for agent in sorted({e["agent"] for e in data["episodes"]}):
            entry = by_agent.setdefault(agent, {"records": [], "envs": set(), "stamps": [],
                                                "dates": []})
            entry["dates"].append(data["stamp"]["date_utc"])
            entry["records"].append(part)
            entry["envs"] |= {e["env"] for e in data["episodes"] if e["agent"] == agent}
            entry["stamps"].append({k: data["stamp"].get(k) for k in STAMP_KEYS})
    for agent, entry in sorted(by_agent.items()):
        folder = BOARD / agent
        folder.mkdir(parents=True, exist_ok=True)
        stamps = {json.dumps(s, sort_keys=True) for s in entry["stamps"]}
        stamp = json.loads(sorted(stamps)[0]) if len(stamps) == 1 else {"parts": [
            json.loads(s) for s in sorted(stamps)]}
        payload = {
            "format": FORMAT,
            "agent": {"name": agent, "spec": agent, "path": None, "sha256": agent_hash(agent)},
            "envs": sorted(entry["envs"]),
            "records": [os.path.relpath(p, folder) for p in entry["records"]],
            "stamp": {"kinexplore": __version__, **stamp, "date_utc": max(entry["dates"])},
        }
        (folder / SUBMISSION_FILE).write_text(dump_json(payload) + "\n")
        print(f"{folder.relative_to(ROOT)}: {len(entry['records'])} records on "
              f"{len(entry['envs'])} ids")


if __name__ == "__main__":
    main()
