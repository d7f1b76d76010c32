"""Run records: strict JSON, a folder proven writable before a run, and the error both the
library and the command line raise for what the user asked."""

from __future__ import annotations

import json
import math
import os
import uuid
from pathlib import Path


class UserError(ValueError):
    """A user error: reported as one line on stderr with exit code 2.

    A :class:`ValueError`, so that library callers may catch it as one."""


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
        raise UserError(f"{option} {folder} cannot be written: {reason}") from err
    return folder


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
