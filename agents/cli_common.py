"""Shared pieces of the command line: one-line errors and JSON output."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import uuid
from pathlib import Path
from typing import Any, NoReturn, TypeAlias


class CliError(ValueError):
    """A user error: reported as one line on stderr with exit code 2.

    A :class:`ValueError`, so that library callers may catch it as one."""


class Parser(argparse.ArgumentParser):
    """argparse with a single-line error message (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


Subcommands: TypeAlias = "argparse._SubParsersAction[Parser]"
"""What each command's ``add_parser`` adds its subcommand parser to (``add_subparsers``)."""


def writable_folder(path: str | Path, option: str = "--out") -> Path:
    """Create the folder ``path`` if needed and prove it can be written (a probe file is
    written and removed), so that a run never ends with results it cannot save."""
    folder = Path(path)
    probe = folder / f".kinexplore-probe-{uuid.uuid4().hex}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(probe, "x") as f:
            f.write("probe\n")
        os.remove(probe)
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise CliError(f"{option} {folder} cannot be written: {reason}") from err
    return folder


def parse_json_object(text: str, option: str, example: str) -> dict[str, Any]:
    """``text`` as a JSON object; a :class:`CliError` naming ``option`` otherwise."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise CliError(f"{option} is not valid JSON: {err}") from err
    if not isinstance(value, dict):
        raise CliError(f"{option} must be a JSON object, e.g. {example}; got "
                       f"{type(value).__name__}")
    return value


def _clean(obj: object) -> object:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item"):  # numpy scalars
        return _clean(obj.item())
    return obj


def dump_json(obj: object) -> str:
    """Strict JSON (non-finite numbers become null)."""
    return json.dumps(_clean(obj), indent=2, allow_nan=False)
