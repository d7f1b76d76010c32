"""Shared pieces of the command line: one-line errors and JSON output."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import NoReturn


class CliError(Exception):
    """A user error: reported as one line on stderr with exit code 2."""


class Parser(argparse.ArgumentParser):
    """argparse with a single-line error message (no usage dump)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _clean(obj):
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item"):  # numpy scalars
        return _clean(obj.item())
    return obj


def dump_json(obj) -> str:
    """Strict JSON (non-finite numbers become null)."""
    return json.dumps(_clean(obj), indent=2, allow_nan=False)
