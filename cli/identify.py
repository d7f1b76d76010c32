"""``kinexplore identify``: offline identification of recorded relative poses."""

from __future__ import annotations

import argparse
import csv
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..agents.records import UserError, dump_json
from ..identification import (
    DEFAULT_CANDIDATES,
    STRUCTURES,
    IdentifiabilityWarning,
    IdentificationError,
    IdentificationResult,
    SelectionResult,
    chain_model,
    display_name,
    fit_joints,
    identify,
    samples_needed,
    select_structure,
)
from ..identification.method1 import ELIMINABLE
from ..identification.method2 import pose_residuals
from ..identification.selection import describe
from .common import Subcommands, parse_json_object

HEADER = ("x", "y", "phi")
COMMENT = "#"
BOM = "\ufeff"
RESIDUAL_WARNING_RATIO = 3.0
"""A forced structure whose residual, in units of the stated --noise, exceeds this (the square
root of chi-square per residual degree of freedom, dimensionless) is reported as not describing
the data.  A right structure leaves about 1 (chi-square per dof has mean 1), and a noise std
known to within a factor of three cannot explain more; a missing joint leaves residuals on the
scale of that joint's motion, orders of magnitude above sensor noise."""
STRUCTURE_CHOICES = ["rigid", *STRUCTURES[1:], "auto"]


def add_parser(sub: Subcommands) -> None:
    p = sub.add_parser(
        "identify",
        help="identify a linkage from recorded relative poses (CSV with columns x,y,phi)",
        description="Identify the constants of a planar linkage from relative poses of arm 2's "
        "end effector in arm 1's (CSV with a header naming the columns x, y, phi, in metres "
        "and radians; other columns such as a timestamp are ignored, lines starting with # "
        "are comments).",
    )
    p.add_argument("data", help="CSV file (- for standard input), one relative pose per row")
    p.add_argument("--columns", default=",".join(HEADER), metavar="X,Y,PHI",
                   help="the names of the x, y and phi columns in the header "
                   f"(default {','.join(HEADER)})")
    p.add_argument("--structure", default="auto", choices=STRUCTURE_CHOICES,
                   help="joint types between the grasps, or auto to select by BIC (default)")
    p.add_argument("--method", default="II", choices=["I", "II"],
                   help="II: joint variables kept as unknowns (default); I: eliminated")
    p.add_argument("--init", help='initial constants as a JSON object, e.g. \'{"a0": 0.3, ...}\'')
    p.add_argument("--noise", help="known noise std: one number (m and rad) or POS,ANGLE; "
                   "a forced --structure whose residual is far above it is warned about")
    p.add_argument("--validate", metavar="HELDOUT.csv",
                   help="held-out poses: report the model's prediction error on them")
    p.add_argument("--max-iter", type=int, default=200, help="iteration limit (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random restarts")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=run)


def read_poses(path: str, columns: tuple[str, ...] = HEADER) -> np.ndarray:
    """Relative poses from a CSV file (``-``: standard input) as an (l, 3) array.

    The first line that is neither blank nor a ``#`` comment is the header; ``columns`` name
    the x, y, phi columns in it (case does not matter), and any other columns, such as a
    timestamp, are ignored.  A UTF-8 byte-order mark is allowed.  A malformed row is reported
    with its line number.
    """
    name = "<stdin>" if path == "-" else path
    lines = _read_text(path).splitlines()
    first = next((i for i, line in enumerate(lines) if _is_content(line)), None)
    wanted = ",".join(columns)
    if first is None:
        raise UserError(f"{name} is empty; expected a header with the columns {wanted}")
    header_line = lines[first]
    header = [cell.strip().lower() for cell in _cells(header_line)]
    missing = [c for c in columns if c not in header]
    if missing:
        raise UserError(f"{name}:{first + 1}: header {header_line.strip()!r} has no column "
                       f"{', '.join(missing)}; expected {wanted} (name others with --columns)")
    index = [header.index(c) for c in columns]
    rest = lines[first + 1:]
    # every row at once with numpy's CSV parser when all cells are numbers: first the rows as
    # they come (most files have no comment or blank line among them), then the rows left
    # once those are dropped; otherwise (or if anything is amiss) row by row, which names the
    # first bad line
    table = _table(rest, len(header)) if rest and _is_content(rest[0]) else None
    body = None
    if table is None:
        body = [(number, line) for number, line in enumerate(rest, first + 2)
                if _is_content(line)]
        if not body:
            raise UserError(f"{name} has no samples")
        table = _table([line for _, line in body], len(header))
    if table is not None:
        data = table[:, index]
        if np.all(np.isfinite(data)):
            return data
    if body is None:
        body = list(enumerate(rest, first + 2))
    return _rows_one_by_one(name, body, header, index)


def _is_content(line: str) -> bool:
    """Whether a line of the file holds cells (it is neither blank nor a comment)."""
    return bool(line.strip()) and not line.lstrip().startswith(COMMENT)


def _table(rows: list[str], width: int) -> np.ndarray | None:
    """``rows`` parsed at once by numpy's CSV parser, if each is ``width`` numbers (else None:
    a cell that is no number, a row of another width, or a row the parser skipped)."""
    try:
        table = np.loadtxt(rows, delimiter=",", quotechar='"', ndmin=2, dtype=float)
    except ValueError:
        return None
    return table if table.shape == (len(rows), width) else None


def _rows_one_by_one(name: str, body: list[tuple[int, str]], header: list[str],
                     index: list[int]) -> np.ndarray:
    """The sample rows read line by line; a one-line error naming the first bad one."""
    data = np.empty((len(body), len(index)))
    for row, (number, line) in enumerate(body):
        cells = _cells(line)
        if len(cells) != len(header):
            raise UserError(f"{name}:{number}: expected {len(header)} values, got {len(cells)}")
        try:
            data[row] = [float(cells[i]) for i in index]
        except ValueError as err:
            raise UserError(f"{name}:{number}: not a number ({err})") from err
        if not np.all(np.isfinite(data[row])):
            raise UserError(f"{name}:{number}: NaN or inf in {line.strip()!r}")
    return data


def _read_text(path: str) -> str:
    """The text of ``path`` (``-``: standard input), without a UTF-8 byte-order mark."""
    try:
        if path == "-":
            stream = getattr(sys.stdin, "buffer", None)
            text = stream.read().decode("utf-8-sig") if stream else sys.stdin.read()
            return text.removeprefix(BOM)
        file = Path(path)
        if not file.is_file():
            raise UserError(f"no such file: {path}")
        return file.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"cannot read {path}: {err}") from err


def _cells(line: str) -> list[str]:
    """One CSV line's cells (quoted cells allowed)."""
    return next(csv.reader([line]))


def parse_columns(text: str) -> tuple[str, ...]:
    """``--columns``: the names of the x, y and phi columns, comma separated."""
    names = tuple(c.strip().lower() for c in text.split(","))
    if len(names) != len(HEADER) or not all(names) or len(set(names)) != len(names):
        raise UserError(f"--columns must be three distinct column names for "
                       f"{','.join(HEADER)}, got {text!r}")
    return names


def parse_noise(text: str | None) -> tuple[float, float] | float | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as err:
        raise UserError(f"--noise must be a number or POS,ANGLE, got {text!r}") from err
    if len(values) not in (1, 2) or not all(np.isfinite(values)) or min(values) <= 0:
        raise UserError(f"--noise must be one or two positive numbers, got {text!r}")
    return (values[0], values[1]) if len(values) == 2 else values[0]


def parse_init(text: str | None, structure: str) -> dict[str, float] | None:
    if text is None:
        return None
    if structure == "auto":
        raise UserError("--init needs an explicit --structure (the constants depend on it)")
    init = parse_json_object(text, "--init", '{"a0": 0.25, ...} (constants by name)')
    names = chain_model(structure).param_names
    if set(init) != set(names):
        raise UserError(f"--init must give exactly {list(names)} for structure {structure}")
    try:
        return {k: float(v) for k, v in init.items()}
    except (TypeError, ValueError) as err:
        raise UserError(f"--init values must be numbers: {err}") from err


def noise_ratio(result: IdentificationResult) -> float | None:
    """The residual in units of a known noise: sqrt(chi-square / dof), about 1 for a right
    structure (``result`` fitted with a noise model, whose whitened cost it reads)."""
    if result.dof <= 0:
        return None
    return float(np.sqrt(2.0 * result.cost / result.dof))


def check_enough_for_selection(n_samples: int, candidates: Sequence[str]) -> None:
    """Structure selection needs enough samples to fit every candidate (the identifiability
    count, :func:`~kinexplore.identification.samples_needed`): with fewer, the candidates the
    data cannot fit would drop out and the simplest one would win by default."""
    needed = {s: samples_needed(chain_model(s)) for s in candidates}
    short = {s: n for s, n in needed.items() if n > n_samples}
    if short:
        raise UserError(
            f"{n_samples} samples cannot choose a structure: "
            f"{', '.join(f'{display_name(s)} needs {n}' for s, n in short.items())} (its "
            f"3 l equations must outnumber its k + p l unknowns); record at least "
            f"{max(short.values())} samples or force one with --structure")


def run(args: argparse.Namespace) -> int:
    if args.max_iter < 1:
        raise UserError(f"--max-iter must be at least 1, got {args.max_iter}")
    columns = parse_columns(args.columns)
    if args.data == "-" and args.validate == "-":
        raise UserError("only one of the data and --validate can be read from standard input")
    z = read_poses(args.data, columns)
    heldout = read_poses(args.validate, columns) if args.validate else None
    noise = parse_noise(args.noise)
    init = parse_init(args.init, args.structure)
    # Method I exists for the structures whose joint variables can be eliminated.
    candidates = ELIMINABLE if args.method == "I" else DEFAULT_CANDIDATES
    if args.structure == "auto":
        check_enough_for_selection(len(z), candidates)
    selection = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IdentifiabilityWarning)
        try:
            if args.structure == "auto":
                selection = select_structure(
                    z, candidates, noise=noise, method=args.method, seed=args.seed,
                    max_iter=args.max_iter,
                )
                result = selection.best
            else:
                result = identify(z, args.structure, method=args.method, x0=init, noise=noise,
                                  seed=args.seed, max_iter=args.max_iter, warn=True)
        except IdentificationError as err:
            raise UserError(str(err)) from err
    if not result.converged:
        raise UserError(
            f"the fit of structure {display_name(result.structure)} did not converge in "
            f"{result.iterations} iterations ({result.message}); try --init or more varied data"
        )
    notes = [str(w.message) for w in caught if issubclass(w.category, IdentifiabilityWarning)]
    ratio = noise_ratio(result) if noise is not None else None
    if selection is None and ratio is not None and ratio > RESIDUAL_WARNING_RATIO:
        notes.append(
            f"the residuals are {ratio:.3g} times the stated noise (more than "
            f"{RESIDUAL_WARNING_RATIO:g}): structure {display_name(result.structure)} does not "
            "describe these data, or --noise is too small; compare --structure auto")
    out = result.to_dict()
    out["validation_rms"] = None
    if heldout is not None:
        q = fit_joints(result.structure, result.x, heldout)
        r = pose_residuals(chain_model(result.structure), result.x, q, heldout)
        out["validation_rms"] = {
            "position_m": float(np.sqrt(np.mean(r[:, 0] ** 2 + r[:, 1] ** 2))),
            "angle_rad": float(np.sqrt(np.mean(r[:, 2] ** 2))),
        }
    if selection is not None:
        out["selection"] = {
            "bic": selection.bic, "probabilities": selection.probabilities,
            "skipped": selection.skipped,
        }
    if args.json:
        print(dump_json(out))
    else:
        print(format_result(out, selection))
    for note in notes:
        print(f"kinexplore identify: warning: {note}", file=sys.stderr)
    return 0


def format_result(out: dict[str, Any], selection: SelectionResult | None) -> str:
    lines = [f"structure: {display_name(out['structure'])}"
             f"   ({out['n_samples']} samples, {out['iterations']} iterations, "
             f"residual rms {out['residual_rms']:.3g})"]
    lines.append(f"  {'constant':<8} {'value':>12} {'std':>12}  unit")
    for name, value in out["params"].items():
        std = out["std"][name]
        if name.startswith("theta"):
            std_text = f"{np.degrees(std):12.4f}" if std is not None else f"{'undetermined':>12}"
            lines.append(f"  {name:<8} {np.degrees(value):12.4f} {std_text}  deg")
        else:
            std_text = f"{std * 1e3:12.4f}" if std is not None else f"{'undetermined':>12}"
            lines.append(f"  {name:<8} {value * 1e3:12.4f} {std_text}  mm")
    if out["validation_rms"]:
        v = out["validation_rms"]
        lines.append(f"held-out prediction error: {v['position_m'] * 1e3:.4g} mm, "
                     f"{np.degrees(v['angle_rad']):.4g} deg (rms)")
    if selection is not None:
        lines.append("evidence:")
        lines.extend("  " + row for row in describe(selection).splitlines())
        for s, why in selection.skipped.items():
            lines.append(f"  {display_name(s):>9}  skipped: {why}")
    return "\n".join(lines)
