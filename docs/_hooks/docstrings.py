"""Griffe extension: the package's docstrings read as they are written.

The docstrings are numpy-style with two habits of their own, translated here before
mkdocstrings parses them (nothing in the source changes):

* Sphinx-style roles such as ``:func:`identify``` or
  ``:class:`~kinexplore.envs.wrappers.BoxActionWrapper``` become Markdown code spans of the
  name (its last dotted part when it starts with ``~``); ````code```` is a Markdown code span
  already.  A paragraph ending in ``::`` (a literal block follows) ends in ``:``: the indented
  block after it is a Markdown code block as it stands.
* An entry of a Parameters or Attributes section is written ``name : description`` on one
  line, because the types come from the annotations.  numpy's form puts a type there, so each
  entry becomes the name alone with its description indented below it.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:func|class|mod|attr|data|meth|obj|exc):`(~?)([^`]+)`")
SECTIONS = ("Parameters", "Attributes", "Other Parameters")
ENTRY = re.compile(r"^(?P<names>\*{0,2}\w+(?:, \*{0,2}\w+)*) : (?P<text>.+)$")
UNDERLINE = re.compile(r"^-{3,}$")


def _role(match: re.Match) -> str:
    short, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if short else target}`"


def translate(text: str) -> str:
    """The docstring ``text`` in the form mkdocstrings' numpy parser and Markdown expect."""
    lines = ROLE.sub(_role, text).splitlines()
    out: list[str] = []
    in_section = False
    for k, line in enumerate(lines):
        following = lines[k + 1] if k + 1 < len(lines) else ""
        if UNDERLINE.match(following.strip()):
            in_section = line.strip() in SECTIONS
        entry = ENTRY.match(line) if in_section else None
        if entry:
            out += [entry["names"], "    " + entry["text"]]
            continue
        if in_section and line and not line.startswith(" ") and not UNDERLINE.match(line) \
                and line.strip() not in SECTIONS:
            in_section = False
        if line.rstrip().endswith("::"):
            line = line.rstrip()[:-1]
        out.append(line)
    return "\n".join(out)


class ProjectDocstrings(griffe.Extension):
    """Apply :func:`translate` to every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = translate(obj.docstring.value)
