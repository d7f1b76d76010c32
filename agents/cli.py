"""The ``kinexplore`` console script."""

from __future__ import annotations

import sys

from .. import __version__
from . import cmd_evaluate, cmd_identify, cmd_reproduce, cmd_sweep, cmd_train
from .cli_common import CliError, Parser
from .optional import MissingExtra
from .train_config import ConfigError

USER_ERRORS = (CliError, ConfigError, MissingExtra)
"""What the commands report as one line with exit code 2: the CLI's own input errors and the
library's errors about what the user asked for (any other exception is a bug: a traceback)."""


def build_parser() -> Parser:
    parser = Parser(
        prog="kinexplore",
        description="Explore unknown planar linkages with two robot arms "
        "(Kumar, Yun, Bajcsy 1989): score exploration agents, identify linkages from recorded "
        "poses, reproduce the paper's tables, train learned explorers and sweep their recipes.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    cmd_evaluate.add_parser(sub)
    cmd_reproduce.add_parser(sub)
    cmd_identify.add_parser(sub)
    cmd_train.add_parser(sub)
    cmd_sweep.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as err:
        sys.stderr.write(f"kinexplore {args.command}: error: {err}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
