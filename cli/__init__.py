"""The ``kinexplore`` console script.

Each command's module is imported only when that command runs (or when the help lists them
all), so a command loads what it needs and no more: ``identify`` reads no environment, agent
or training code.
"""

from __future__ import annotations

import importlib
import os
import sys
from types import ModuleType

from .. import __version__
from ..agents.optional import MissingExtra
from ..agents.records import UserError
from .common import INTERRUPTED_EXIT, Parser, sigterm_interrupts

COMMANDS = ("evaluate", "list", "reproduce", "identify", "train", "sweep", "leaderboard")
"""Each command, which is also the name of its module in this package (``add_parser`` and the
``run`` it sets) but for those of :data:`MODULES`, in the order the help lists them."""
MODULES = {"list": "listing"}
"""The modules of the commands whose names are Python builtins: a submodule ``list`` would
become the package's attribute and hide the builtin here."""


def serial_blas(command: str | None) -> None:
    """One BLAS thread for a command started afresh (numpy not yet loaded), unless the user
    chose a number; a process that has loaded numpy, such as a test calling :func:`main`, keeps
    its BLAS and its environment as they are.

    Every command's linear algebra works on matrices of a few rows (the at most 5 constants of a
    chain, an episode's per-sample blocks, SB3's rollout buffers; a policy's own arithmetic is
    torch's), which BLAS threads cannot speed up.  OpenBLAS starting its thread pool when numpy
    loads costs 20 ms of ``identify``'s start-up on an idle 2-core machine and 70 ms under load,
    and a pool that spins between calls takes the cores that worker processes need."""
    if command is not None and "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def user_errors() -> tuple[type[Exception], ...]:
    """What the commands report as one line with exit code 2: the CLI's own input errors and
    the library's errors about what the user asked for (any other exception is a bug: a
    traceback).  A training recipe's error counts only once the training code is loaded."""
    errors: tuple[type[Exception], ...] = (UserError, MissingExtra)
    train_config = sys.modules.get("kinexplore.agents.training.train_config")
    return (*errors, train_config.ConfigError) if train_config is not None else errors


def command_module(name: str) -> ModuleType:
    return importlib.import_module(f".{MODULES.get(name, name)}", __name__)


def requested_command(argv: list[str]) -> str | None:
    """The command ``argv`` starts with, if it is one of :data:`COMMANDS` (anything before it
    is a top-level option, ``--help`` or ``--version``, which needs the parser of every
    command)."""
    return argv[0] if argv and argv[0] in COMMANDS else None


def build_parser(only: str | None = None) -> Parser:
    """The parser of every command, or of command ``only`` alone (which parses its own
    arguments the same; the top-level help, which lists every command, needs them all)."""
    parser = Parser(
        prog="kinexplore",
        description="Explore unknown planar linkages with two robot arms "
        "(Kumar, Yun, Bajcsy 1989): score exploration agents, identify linkages from recorded "
        "poses, reproduce the paper's tables, train learned explorers and sweep their recipes.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    for name in COMMANDS if only is None else (only,):
        command_module(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = requested_command(argv)
    serial_blas(command)
    parser = build_parser(command)
    args = parser.parse_args(argv)
    try:
        with sigterm_interrupts():
            return int(args.func(args) or 0)
    except user_errors() as err:
        sys.stderr.write(f"kinexplore {args.command}: error: {err}\n")
        return 2
    except KeyboardInterrupt as err:  # SIGINT, or SIGTERM (Interrupted): one line, no traceback
        detail = str(err) or "stopped by SIGINT"  # a bare KeyboardInterrupt is Ctrl-C's
        sys.stderr.write(f"kinexplore {args.command}: interrupted: {detail}\n")
        return INTERRUPTED_EXIT

