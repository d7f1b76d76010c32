"""mkdocs hook: a page line ``<!-- tested-versions -->`` becomes the table of the versions the
suite last passed against, read from ``constraints.txt`` at build time, so that the page and the
pins cannot disagree.

The rows are the distributions ``pyproject.toml`` names (the core requirements and every
extra's), each at the exact version the constraints file pins; the date is the file's own.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # the docs extra brings tomli there
    import tomli as tomllib

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import Files
from mkdocs.structure.pages import Page
from packaging.requirements import Requirement

MARKER = "<!-- tested-versions -->"
ROOT = Path(__file__).resolve().parents[2]
PIN = re.compile(r"^(?P<name>[A-Za-z0-9._-]+)==(?P<version>\S+)$")
WRITTEN = re.compile(r"on (\d{4}-\d{2}-\d{2})")


def _normalize(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(text: str) -> dict[str, str]:
    """The exact pins of a constraints file, by normalized distribution name."""
    found = {}
    for line in text.splitlines():
        match = PIN.match(line.strip())
        if match:
            found[_normalize(match["name"])] = match["version"]
    return found


def requirement_names(pyproject: dict) -> dict[str, str]:
    """Every distribution the package names for this Python, by normalized name -> the extra
    that brings it ("core" for the package's own requirements)."""
    project = pyproject["project"]
    groups = {"core": project["dependencies"], **project["optional-dependencies"]}
    names: dict[str, str] = {}
    for group, requirements in groups.items():
        for text in requirements:
            requirement = Requirement(text)
            if requirement.marker is None or requirement.marker.evaluate():
                names.setdefault(_normalize(requirement.name), group)
    return names


def table(constraints: str, pyproject: dict) -> str:
    pinned = pins(constraints)
    written = WRITTEN.search(constraints)
    rows = []
    for name, extra in requirement_names(pyproject).items():
        if name not in pinned:
            raise PluginError(f"constraints.txt pins no version of {name!r} ({extra})")
        rows.append(f"| {name} | {pinned[name]} | {extra} |")
    when = f" on {written.group(1)}" if written else ""
    return "\n".join([f"The suite last passed{when} against these releases "
                      "(`constraints.txt`, the exact pins the test command installs with):", "",
                      "| distribution | version | brought by |", "|---|---|---|", *rows])


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    if MARKER not in markdown:
        return markdown
    with open(ROOT / "pyproject.toml", "rb") as f:
        pyproject = tomllib.load(f)
    return markdown.replace(MARKER, table((ROOT / "constraints.txt").read_text(), pyproject))
