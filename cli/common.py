"""Shared pieces of the command line: one-line errors and JSON options."""

from __future__ import annotations

import argparse
import json
import sys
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
