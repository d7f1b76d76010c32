"""``kinexplore sweep``: train every config x training seed, score each run, aggregate."""

from __future__ import annotations

import argparse
import sys

from ..agents.records import UserError, dump_json
from .common import Subcommands


def add_parser(sub: Subcommands) -> None:
    from ..agents.evaluation.parallel import add_execution_arguments

    p = sub.add_parser(
        "sweep",
        help="train every config x training seed, score each on held-out seeds, aggregate",
        description="Train every recipe of a sweep file with every training seed, score each "
        "run on held-out harness episodes and report each recipe's interquartile mean steps to "
        "success (a failure counting as the budget) with a bootstrap confidence interval over the "
        "runs.  Finished runs (their score.json) are kept: running the command again resumes an "
        "interrupted sweep.",
    )
    p.add_argument("--config", metavar="FILE", required=True,
                   help='sweep file: {"configs": {NAME: recipe object or file}, ...} (see '
                   "kinexplore.agents.training.sweep)")
    p.add_argument("--out", metavar="DIR", required=True,
                   help="runs go to DIR/NAME/seed_S; the aggregate to DIR/sweep.json")
    p.add_argument("--train-seeds", metavar="S,S,...",
                   help="training seeds (default: the file's, else 0,1,2)")
    p.add_argument("--json", action="store_true", help="print the aggregate as JSON")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_execution_arguments(p, "training runs")
    p.set_defaults(func=run)


def parse_seeds(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(s) for s in text.split(",")]
    except ValueError as err:
        raise UserError(f"--train-seeds must be whole numbers separated by commas, got "
                       f"{text!r}") from err


def run(args: argparse.Namespace) -> int:
    from ..agents.evaluation.parallel import check_execution
    from ..agents.optional import require_sb3
    from ..agents.training.sweep import format_sweep, read_sweep, run_sweep

    check_execution(args.workers, args.backend, args.address)
    require_sb3()
    sweep = read_sweep(args.config, parse_seeds(args.train_seeds))
    result = run_sweep(sweep, args.out, workers=args.workers, backend=args.backend,
                       address=args.address, progress=not args.no_progress and not args.json)
    if args.json:
        print(dump_json(result))
    else:
        print(format_sweep(result))
        print(f"\nwrote {args.out}/sweep.json", file=sys.stderr)
    return 0
