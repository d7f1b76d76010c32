"""mkdocs hook: the API pages read the package from this checkout, whatever runs the build.

The repository root *is* the package ``kinexplore``, so no folder on ``sys.path`` is named
``kinexplore``.  Left to its own search, griffe (mkdocstrings' loader) then picks up whatever
answers to the name first: run as the ``mkdocs`` console script, that is the ``kinexplore``
console script beside it in the environment's ``bin/`` folder, taken for a namespace package,
and the build fails with "Could not collect 'kinexplore.agents...'".  This hook gives the
Python handler one search path of its own, ahead of ``sys.path``: a temporary folder holding a
link named ``kinexplore`` to the checkout.  The build then reads this checkout's source as
``python -m mkdocs``, the plain ``mkdocs`` and ``mkdocs serve`` do alike, from a checkout folder
of any name and with the virtual environment inside or outside it.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.plugins import event_priority

PACKAGE = "kinexplore"


def _search_folder(root: Path) -> str:
    """A new temporary folder whose one entry, ``kinexplore``, links to ``root``."""
    folder = Path(tempfile.mkdtemp(prefix="kinexplore-docs-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    (folder / PACKAGE).symlink_to(root, target_is_directory=True)
    return str(folder)


@event_priority(100)  # before mkdocstrings reads its handlers' configuration
def on_config(config: MkDocsConfig) -> MkDocsConfig:
    root = Path(config.config_file_path).resolve().parent
    handlers = config.plugins["mkdocstrings"].config.handlers
    python = handlers.setdefault("python", {})
    python["paths"] = [_search_folder(root), *python.get("paths", [])]
    return config
