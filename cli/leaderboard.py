"""``kinexplore leaderboard``: make a submission, verify it by replay, rank the verified ones."""

from __future__ import annotations

import argparse
import sys

from ..agents.records import UserError, dump_json
from ..constants import TEST_SEEDS_FROM
from .common import Parser, Subcommands


def add_parser(sub: Subcommands) -> None:
    p = sub.add_parser(
        "leaderboard",
        help="submit an agent's test-split records, verify them by replay, rank them",
        description="A submission is a folder: an agent (an entry point module:callable, a "
        "model .zip or a shipped agent's name) with its records on the test split (seeds from "
        f"{TEST_SEEDS_FROM}) of one or more ids, stamped with the package's and Gymnasium's "
        "versions and "
        "the agent's sha256.  'submit' makes one from 'kinexplore evaluate --out' results; "
        "'verify' replays a random sample of its episodes, the agent in its own process, and "
        "checks each outcome against its record; 'table' ranks the verified submissions per "
        "id.",
    )
    commands = p.add_subparsers(dest="action", metavar="ACTION", parser_class=Parser)
    commands.required = True
    submit = commands.add_parser(
        "submit", help="make a submission folder from evaluate's results",
        description="Write a submission folder from the results.json files of "
        f"'kinexplore evaluate --seed {TEST_SEEDS_FROM} ... --out DIR' (test-split seeds only): "
        "the episodes of one agent, its model file if it is one, and the stamp.")
    submit.add_argument("results", nargs="+", metavar="RESULTS.json",
                        help="evaluate's results.json (repeatable: several ids or runs)")
    submit.add_argument("--agent", required=True, metavar="SPEC",
                        help="the agent as evaluate was given it: an entry point "
                        "module:callable, a model .zip or a shipped agent's name")
    submit.add_argument("--name", help="the agent's name in the results (default: the name "
                        "evaluate scored it under)")
    submit.add_argument("--path", metavar="DIR",
                        help="a folder holding an entry point's module, copied into the "
                        "submission and put first on the agent process's search path")
    submit.add_argument("--out", required=True, metavar="DIR", help="the submission folder")
    submit.set_defaults(func=run_submit)
    check = commands.add_parser(
        "verify", help="replay a sample of a submission's episodes and check each",
        description="Replay a random sample of the submission's episodes (an ordinary agent "
        "in its own process, the privileged oracle in this one) and check each one's steps, "
        "verdict and structures against its record; the verdict is written to the folder's "
        "verification.json.  Exit 1 if an episode differs, naming it.")
    check.add_argument("folder", metavar="DIR", help="the submission folder")
    check.add_argument("--sample", type=int, metavar="N",
                       help="episodes to replay (default 10; all of them if fewer)")
    check.add_argument("--seed", type=int, default=0,
                       help="seed of the sample's draw (default 0)")
    check.add_argument("--timeout", type=float, metavar="S",
                       help="seconds an agent may take for one step before its episode fails "
                       "(default 120)")
    check.add_argument("--json", action="store_true", help="print the verdict as JSON")
    check.set_defaults(func=run_verify)
    table = commands.add_parser(
        "table", help="rank verified submissions per id",
        description="Rank the verified submissions per id: success, median steps to success, "
        "damage and false identifications with 95 % intervals, and the gap to the oracle "
        "where an oracle submission is among them.  Unverified submissions are left out and "
        "listed.")
    table.add_argument("folders", nargs="+", metavar="DIR", help="submission folders")
    table.add_argument("--seed", type=int, default=0,
                       help="seed of the gap's bootstrap intervals (default 0)")
    table.add_argument("--json", action="store_true", help="print machine-readable JSON")
    table.add_argument("--markdown", action="store_true", help="print Markdown tables")
    table.set_defaults(func=run_table)


def run_submit(args: argparse.Namespace) -> int:
    from ..agents.evaluation.submission import make_submission

    submission = make_submission(args.results, args.agent, args.out, name=args.name,
                                 path=args.path)
    print(f"wrote {submission.folder}: {len(submission.episodes)} episodes of "
          f"{submission.name} on {', '.join(submission.envs)}; next: kinexplore leaderboard "
          f"verify {submission.folder}", file=sys.stderr)
    return 0


def run_verify(args: argparse.Namespace) -> int:
    from ..agents.evaluation.submission import read_submission
    from ..agents.evaluation.verify import DEFAULT_SAMPLE, verify

    if args.timeout is not None and args.timeout <= 0:
        raise UserError(f"--timeout must be positive, got {args.timeout}")
    submission = read_submission(args.folder)
    verdict = verify(submission, args.sample or DEFAULT_SAMPLE, args.seed, args.timeout)
    if args.json:
        print(dump_json(verdict))
    else:
        for c in verdict["checks"]:
            print(f"{'ok  ' if c['ok'] else 'FAIL'} {c['env']} seed {c['seed']}"
                  + (f": {c['detail']}" if c["detail"] else ""))
        word = "passed" if verdict["passed"] else "FAILED"
        print(f"{submission.name}: {word}, {verdict['sample']} of {verdict['of']} episodes "
              "replayed" + ("; the agent changed since its stamp (its sha256 differs)"
                            if verdict["agent_changed"] else ""))
    return 0 if verdict["passed"] else 1


def run_table(args: argparse.Namespace) -> int:
    from ..agents.evaluation.leaderboard import (
        format_leaderboard,
        leaderboard,
        markdown_leaderboard,
    )
    from ..agents.evaluation.submission import read_submissions

    if args.json and args.markdown:
        raise UserError("--json or --markdown, not both")
    board = leaderboard(read_submissions(args.folders), seed=args.seed)
    if args.json:
        print(dump_json(board))
    else:
        print(markdown_leaderboard(board) if args.markdown else format_leaderboard(board))
    return 0
