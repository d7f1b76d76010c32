"""Shared pieces of the command line: one-line errors, interruption and JSON options."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any, NoReturn, TypeAlias

from ..agents.records import UserError


class Parser(argparse.ArgumentParser):
    """argparse with a single-line error message (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


Subcommands: TypeAlias = "argparse._SubParsersAction[Parser]"
"""What each command's ``add_parser`` adds its subcommand parser to (``add_subparsers``)."""


def parse_json_object(text: str, option: str, example: str) -> dict[str, Any]:
    """``text`` as a JSON object; a :class:`UserError` naming ``option`` otherwise."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise UserError(f"{option} is not valid JSON: {err}") from err
    if not isinstance(value, dict):
        raise UserError(f"{option} must be a JSON object, e.g. {example}; got "
                       f"{type(value).__name__}")
    return value


INTERRUPTED_EXIT = 130
"""Exit code of a command stopped by SIGINT or SIGTERM: 128 + SIGINT, the shell's code for a
command stopped with Ctrl-C, for both (one code that says: stopped, what it finished is kept)."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped the command; the message says what was kept (a
    KeyboardInterrupt, so that every cleanup that expects Ctrl-C runs for SIGTERM too)."""


def _raise_interrupted(signum: int, frame: FrameType | None) -> None:
    raise Interrupted(f"stopped by {signal.Signals(signum).name}")


@contextlib.contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`Interrupted` as SIGINT raises
    KeyboardInterrupt (only in the main thread, where Python runs signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
