"""The leaderboard: verified submissions ranked per environment id.

Each id's table has one row per verified submission with episodes on it: the summary's scores
with their 95 % intervals (:func:`~.summary.summary_row`: success, median steps to success,
damage, false identifications) and the gap to the limit, the agent's median steps over the
oracle's on the seeds both solve (:func:`~.gap.gap_to_limit`, its pooled row), where an oracle
submission is among those ranked.  Rows are ranked as the limit's records pick the best agent:
the fewest median steps to success (a failure counts as the budget, so this also reads
success), then the highest success rate.  A privileged agent's row is marked and not ranked:
it is the measured limit, not an entry.  A submission that is not verified
(:func:`~.verify.is_verified`) is left out and listed with the reason.
"""

from __future__ import annotations

from typing import Any

from ..records import UserError
from .gap import ALL_STRUCTURES, gap_to_limit
from .submission import Submission
from .summary import PRIVILEGED_MARK, summary_row
from .verify import is_verified, verification_of


def _gaps(submissions: list[Submission], seed: int) -> dict[tuple[str, str], Any]:
    limits = [s for s in submissions if s.privileged]
    if not limits:
        return {}
    limit = limits[0]
    episodes = [e for s in submissions for e in s.episodes]
    rows = gap_to_limit(episodes, limit=limit.name, seed=seed)
    return {(g.env, g.agent): g for g in rows if g.structure == ALL_STRUCTURES}


def _rank_key(row: dict[str, Any]) -> tuple[float, float]:
    return (row["median_steps_to_success"], -row["success_rate"])


def leaderboard(submissions: list[Submission], seed: int = 0) -> dict[str, Any]:
    """Per id, the verified submissions' rows, ranked; and the submissions left out.
    ``seed`` seeds the gap's bootstrap (reproducible intervals).  UserError if two
    submissions name their agent alike (their rows and gaps would mix)."""
    names = [s.name for s in submissions]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise UserError(f"two submissions name their agent {twice[0]!r}: each agent is ranked "
                        "under a name of its own")
    verified, excluded = [], []
    for s in submissions:
        ok, why = is_verified(s)
        if ok:
            verified.append(s)
        else:
            excluded.append({"agent": s.name, "folder": str(s.folder), "reason": why})
    gaps = _gaps(verified, seed)
    tables: dict[str, list[dict[str, Any]]] = {}
    for s in verified:
        verdict = verification_of(s) or {}
        for env in sorted({e.env for e in s.episodes}):
            row = summary_row(s.name, env, [e for e in s.episodes if e.env == env])
            gap = gaps.get((env, s.name))
            row.update({
                "gap": None if gap is None or gap.seeds == 0 else gap.ratio,
                "gap_ci": None if gap is None or gap.seeds == 0 else list(gap.interval),
                "sha256": s.sha256, "kinexplore": s.stamp.get("kinexplore"),
                "verified": f"{verdict.get('sample')} of {verdict.get('of')} replayed",
            })
            tables.setdefault(env, []).append(row)
    for rows in tables.values():
        rows.sort(key=lambda r: (r["privileged"], *_rank_key(r)))
        rank = 0
        for row in rows:
            rank += not row["privileged"]
            row["rank"] = None if row["privileged"] else rank
    return {"envs": dict(sorted(tables.items())), "excluded": excluded}


def _cells(row: dict[str, Any]) -> list[str]:
    lo, hi = row["median_steps_ci"]
    gap = "-" if row["gap"] is None else (f"{row['gap']:.2f}x [{row['gap_ci'][0]:.2f}, "
                                          f"{row['gap_ci'][1]:.2f}]")
    if row["privileged"]:
        gap = "the limit"

    def pct(key: str) -> str:
        ci = row[key.replace("_rate", "_ci")]
        return f"{row[key]:.1%} [{ci[0]:.0%}, {ci[1]:.0%}]"

    return ["-" if row["rank"] is None else str(row["rank"]),
            row["agent"] + (PRIVILEGED_MARK if row["privileged"] else ""), str(row["n"]),
            pct("success_rate"), f"{row['median_steps_to_success']:g} [{lo:g}, {hi:g}]",
            pct("damage_rate"), pct("false_identification_rate"), gap, row["sha256"][:12]]


HEADER = ("rank", "agent", "n", "success", "steps", "damaged", "false id", "gap to oracle",
          "sha256")
NOTE = (f"success: identified confidently, right and within 1 mm / 0.5 deg, undamaged; steps: "
        f"median steps to success (a failure counts as the budget); gap: median steps over the "
        f"oracle's on the seeds both solve; [..]: 95 % intervals;{PRIVILEGED_MARK}: privileged "
        f"(reads the hidden object), the measured limit, not ranked.")


def format_leaderboard(board: dict[str, Any]) -> str:
    """The leaderboard as plain-text tables, one per id."""
    lines: list[str] = []
    for env, rows in board["envs"].items():
        cells = [list(HEADER), *(_cells(r) for r in rows)]
        widths = [max(len(c[k]) for c in cells) for k in range(len(HEADER))]
        lines += ["", env]
        lines += ["  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
                  for line in cells]
    lines += ["", NOTE]
    lines += [f"left out: {x['agent']} ({x['folder']}): {x['reason']}" for x in board["excluded"]]
    return "\n".join(lines).lstrip("\n")


def markdown_leaderboard(board: dict[str, Any]) -> str:
    """The leaderboard as Markdown tables, one section per id (the docs page)."""
    lines: list[str] = []
    for env, rows in board["envs"].items():
        lines += [f"### {env}", "", "| " + " | ".join(HEADER) + " |",
                  "|" + "---|" * len(HEADER)]
        lines += ["| " + " | ".join(c.replace("|", "\\|") for c in _cells(r)) + " |"
                  for r in rows]
        lines.append("")
    lines.append(NOTE.replace(PRIVILEGED_MARK, " \\*", 1))
    if board["excluded"]:
        lines += ["", "Left out:", ""]
        lines += [f"- {x['agent']}: {x['reason']}" for x in board["excluded"]]
    return "\n".join(lines)
