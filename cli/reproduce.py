"""``kinexplore reproduce``: the paper's Tables I and II recomputed beside the printed numbers."""

from __future__ import annotations

import argparse

import numpy as np

from ..agents.records import dump_json
from ..identification import paper
from ..identification.result import IdentificationResult
from .common import Subcommands


def add_parser(sub: Subcommands) -> None:
    p = sub.add_parser(
        "reproduce",
        help="recompute the paper's Tables I and II and print them beside the paper's numbers",
        description="Recompute Table I (online Method I, Example 1) and Table II (Method II, "
        "Example 2) of Kumar, Yun and Bajcsy (1989) from the tables' own poses and initial "
        "guesses, and point out where the printed tables disagree with themselves.",
    )
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.add_argument("--seed", type=int, default=0, help="unused: the reproduction is exact")
    p.set_defaults(func=run)


def _table1_rows(estimates: np.ndarray) -> list[dict]:
    return [{"n": n, "a0": float(e[0]), "a1": float(e[1]),
             "theta0_deg": float(np.degrees(e[2])), "theta2_deg": float(np.degrees(e[3]))}
            for n, e in enumerate(estimates, start=1)]


def _table2_rows(result: IdentificationResult) -> list[dict]:
    rows = []
    for h in result.history[1:]:
        x = h["x"]
        rows.append({"n": h["iteration"], "a0": x[0], "a1": x[1], "a2": x[2],
                     "theta0_deg": float(np.degrees(x[3])),
                     "theta3_deg": float(np.degrees(x[4]))})
    return rows


def build_report() -> dict:
    printed2 = paper.printed_poses(paper.TABLE2_DATA)
    checks2 = paper.check_rows("RR", paper.TABLE2_TRUTH, printed2)
    bad_rows = [c.n for c in checks2 if not c.consistent]
    with np.errstate(all="ignore"):
        table1_printed = paper.reproduce_table1(rebuilt=False)
    table2 = paper.reproduce_table2(rebuilt=True)
    table2_printed = paper.reproduce_table2(rebuilt=False)
    keep = [i for i in range(len(printed2)) if i not in bad_rows]
    table2_clean = paper.reproduce_table2(rebuilt=False, rows=keep)

    flips = sorted({float(v) for v in paper.TABLE2_ESTIMATES[4:10, 5]})
    inconsistencies = [
        "Table I and II print z1, z2 rounded to 1 cm; the two-sample online Method I diverges on "
        "those rounded values, so the main rows use poses rebuilt on the stated true linkage "
        "(printed z3 kept, positions recomputed).",
    ]
    for c in checks2:
        if not c.consistent:
            inconsistencies.append(
                f"Table II row n={c.n} does not fit the stated truth (0.2, 0.3, 0.2, 0, 180 deg): "
                f"its position is {c.position_error_m * 1e3:.1f} mm from the nearest pose the "
                f"true glasses can reach, beyond the 7 mm that rounding can explain."
            )
    inconsistencies.append(
        "Table II B's theta3 flips between " + " and ".join(f"{v:.2f}" for v in flips)
        + " deg for iterations 5-10: the same angle family printed on both sides of 180 deg, "
        "a wrapping defect (compared modulo 360 deg they differ by 5.73 deg)."
    )
    return {
        "table1": _table1_rows(paper.reproduce_table1(rebuilt=True)),
        "table2": _table2_rows(table2),
        "table2_converged": table2.converged,
        "paper_table1": [
            {"n": int(r[0]), "a0": r[4], "a1": r[5], "theta0_deg": r[6], "theta2_deg": r[7]}
            for r in paper.TABLE1[1:]
        ],
        "paper_table2": [
            {"n": int(r[0]), "a0": r[1], "a1": r[2], "a2": r[3], "theta0_deg": r[4],
             "theta3_deg": r[5]} for r in paper.TABLE2_ESTIMATES
        ],
        "table1_printed_data": _table1_rows(table1_printed),
        "table2_printed_data": {"converged": table2_printed.converged,
                                "iterations": table2_printed.iterations,
                                "rows": _table2_rows(table2_printed)[-1:]},
        "table2_printed_data_without_inconsistent_rows": {
            "dropped_rows": bad_rows, "converged": table2_clean.converged,
            "iterations": table2_clean.iterations, "rows": _table2_rows(table2_clean)[-1:],
            "std": table2_clean.std_dict,
        },
        "inconsistencies": inconsistencies,
    }


def _fmt(v: float, width: int = 9, digits: int = 2) -> str:
    return f"{v:{width}.{digits}f}" if np.isfinite(v) and abs(v) < 1e7 else f"{'diverged':>{width}}"


def format_report(rep: dict) -> str:
    out = ["Table I  (Example 1, scissors; online Method I from (1, 1, 45, 120 deg))",
           f"{'n':>3} | {'ours: a0':>9}{'a1':>9}{'theta0':>9}{'theta2':>9} |"
           f" {'paper: a0':>9}{'a1':>9}{'theta0':>9}{'theta2':>9}"]
    for ours, theirs in zip(rep["table1"], rep["paper_table1"], strict=True):
        out.append(f"{ours['n']:>3} | " + "".join(_fmt(ours[k]) for k in
                   ("a0", "a1", "theta0_deg", "theta2_deg")) + " | " +
                   "".join(_fmt(theirs[k]) for k in ("a0", "a1", "theta0_deg", "theta2_deg")))
    out.append("")
    out.append("Table II (Example 2, glasses; Method II Gauss-Newton from "
               "(0.1, 0.4, 0.25, 10, 160 deg))")
    out.append(f"{'n':>3} | {'ours: a0':>9}{'a1':>9}{'a2':>9}{'theta0':>9}{'theta3':>9} |"
               f" {'paper: a0':>9}{'a1':>9}{'a2':>9}{'theta0':>9}{'theta3':>9}")
    keys = ("a0", "a1", "a2", "theta0_deg", "theta3_deg")
    ours_rows = rep["table2"]
    for i, theirs in enumerate(rep["paper_table2"]):
        left = ("".join(_fmt(ours_rows[i][k]) for k in keys) if i < len(ours_rows)
                else f"{'(converged)':>45}")
        out.append(f"{theirs['n']:>3} | {left} | " + "".join(_fmt(theirs[k]) for k in keys))
    clean = rep["table2_printed_data_without_inconsistent_rows"]
    last = clean["rows"][-1]
    out.append("")
    out.append("On the printed (rounded) poses:")
    t1p = rep["table1_printed_data"]
    out.append("  Table I online Method I: n=1 gives " + ", ".join(
        _fmt(t1p[0][k], 0) for k in ("a0", "a1", "theta0_deg", "theta2_deg"))
        + f"; n=10 gives theta2 = {_fmt(t1p[-1]['theta2_deg'], 0)} deg")
    p2 = rep["table2_printed_data"]
    out.append(f"  Table II, all rows: converged = {p2['converged']} after {p2['iterations']} "
               "iterations")
    out.append(f"  Table II without rows {clean['dropped_rows']}: "
               + ", ".join(f"{k} = {_fmt(last[k], 0, 3)}" for k in keys)
               + f" ({clean['iterations']} iterations)")
    out.append("")
    out.append("Where the paper disagrees with itself:")
    out.extend(f"  - {line}" for line in rep["inconsistencies"])
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    rep = build_report()
    print(dump_json(rep) if args.json else format_report(rep))
    return 0
