"""``kinexplore identify``: offline identification of recorded relative poses."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..identification import (
    DEFAULT_CANDIDATES,
    STRUCTURES,
    IdentifiabilityWarning,
    IdentificationError,
    chain_model,
    display_name,
    fit_joints,
    identify,
    select_structure,
)
from ..identification.method1 import ELIMINABLE
from ..identification.method2 import pose_residuals
from ..identification.selection import describe
from .cli_common import CliError, dump_json, parse_json_object

HEADER = ("x", "y", "phi")
STRUCTURE_CHOICES = ["rigid", *STRUCTURES[1:], "auto"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify a linkage from recorded relative poses (CSV with columns x,y,phi)",
        description="Identify the constants of a planar linkage from relative poses of arm 2's "
        "end effector in arm 1's (CSV header x,y,phi; metres and radians).",
    )
    p.add_argument("data", help="CSV file with header x,y,phi, one relative pose per row")
    p.add_argument("--structure", default="auto", choices=STRUCTURE_CHOICES,
                   help="joint types between the grasps, or auto to select by BIC (default)")
    p.add_argument("--method", default="II", choices=["I", "II"],
                   help="II: joint variables kept as unknowns (default); I: eliminated")
    p.add_argument("--init", help='initial constants as a JSON object, e.g. \'{"a0": 0.3, ...}\'')
    p.add_argument("--noise", help="known noise std: one number (m and rad) or POS,ANGLE")
    p.add_argument("--validate", metavar="HELDOUT.csv",
                   help="held-out poses: report the model's prediction error on them")
    p.add_argument("--max-iter", type=int, default=200, help="iteration limit (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random restarts")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON")
    p.set_defaults(func=run)


def read_poses(path: str) -> np.ndarray:
    """Read a CSV of relative poses, checking header, numbers and finiteness."""
    file = Path(path)
    if not file.is_file():
        raise CliError(f"no such file: {path}")
    try:
        lines = file.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise CliError(f"cannot read {path}: {err}") from err
    if not lines:
        raise CliError(f"{path} is empty; expected a header x,y,phi")
    header = tuple(c.strip().lower() for c in lines[0].split(","))
    if header != HEADER:
        raise CliError(f"{path}: header must be x,y,phi, got {lines[0]!r}")
    body = [line for line in lines[1:] if line.strip()]
    if not body:
        raise CliError(f"{path} has no samples")
    try:
        data = np.loadtxt(body, delimiter=",", ndmin=2, dtype=float)
    except ValueError:
        data = None
    if data is None or data.shape[1] != 3:
        _report_bad_row(path, lines)
    if not np.all(np.isfinite(data)):
        _report_bad_row(path, lines)
    return data


def _report_bad_row(path: str, lines: list[str]) -> NoReturn:
    """Find the first malformed row and raise a one-line error naming it."""
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != 3:
            raise CliError(f"{path}:{number}: expected 3 values, got {len(cells)}")
        try:
            values = [float(c) for c in cells]
        except ValueError as err:
            raise CliError(f"{path}:{number}: not a number ({err})") from err
        if not all(np.isfinite(values)):
            raise CliError(f"{path}:{number}: NaN or inf in {line.strip()!r}")
    raise CliError(f"{path}: cannot be read as numbers")  # pragma: no cover


def parse_noise(text: str | None):
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as err:
        raise CliError(f"--noise must be a number or POS,ANGLE, got {text!r}") from err
    if len(values) not in (1, 2) or not all(np.isfinite(values)) or min(values) <= 0:
        raise CliError(f"--noise must be one or two positive numbers, got {text!r}")
    return tuple(values) if len(values) == 2 else values[0]


def parse_init(text: str | None, structure: str):
    if text is None:
        return None
    if structure == "auto":
        raise CliError("--init needs an explicit --structure (the constants depend on it)")
    init = parse_json_object(text, "--init", '{"a0": 0.25, ...} (constants by name)')
    names = chain_model(structure).param_names
    if set(init) != set(names):
        raise CliError(f"--init must give exactly {list(names)} for structure {structure}")
    try:
        return {k: float(v) for k, v in init.items()}
    except (TypeError, ValueError) as err:
        raise CliError(f"--init values must be numbers: {err}") from err


def run(args) -> int:
    if args.max_iter < 1:
        raise CliError(f"--max-iter must be at least 1, got {args.max_iter}")
    z = read_poses(args.data)
    heldout = read_poses(args.validate) if args.validate else None
    noise = parse_noise(args.noise)
    init = parse_init(args.init, args.structure)
    selection = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IdentifiabilityWarning)
        try:
            if args.structure == "auto":
                # Method I exists for the structures whose joint variables can be eliminated.
                candidates = ELIMINABLE if args.method == "I" else DEFAULT_CANDIDATES
                selection = select_structure(
                    z, candidates, noise=noise, method=args.method, seed=args.seed,
                    max_iter=args.max_iter,
                )
                result = selection.best
            else:
                result = identify(z, args.structure, method=args.method, x0=init, noise=noise,
                                  seed=args.seed, max_iter=args.max_iter, warn=True)
        except IdentificationError as err:
            raise CliError(str(err)) from err
    if not result.converged:
        raise CliError(
            f"the fit of structure {display_name(result.structure)} did not converge in "
            f"{result.iterations} iterations ({result.message}); try --init or more varied data"
        )
    notes = [str(w.message) for w in caught if issubclass(w.category, IdentifiabilityWarning)]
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


def format_result(out: dict, selection) -> str:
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
