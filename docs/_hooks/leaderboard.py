"""mkdocs hook: a page line ``<!-- leaderboard -->`` becomes the leaderboard, ranked at build
time from the committed submissions under ``leaderboard/`` (each folder's ``submission.json``
and ``verification.json``), so that the page and the records cannot disagree.

A submission left out (not verified, or its records changed after their verification) is
listed under the tables with the reason; a build with no verified submission fails.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.exceptions import PluginError
from mkdocs.structure.files import Files
from mkdocs.structure.pages import Page

MARKER = "<!-- leaderboard -->"
ROOT = Path(__file__).resolve().parents[2]
BOARD = ROOT / "leaderboard"


def render(board_dir: Path = BOARD) -> str:
    """The leaderboard's Markdown from the submissions in ``board_dir``."""
    from kinexplore.agents.evaluation.leaderboard import leaderboard, markdown_leaderboard
    from kinexplore.agents.evaluation.submission import SUBMISSION_FILE, read_submissions

    folders = sorted(p for p in board_dir.iterdir() if (p / SUBMISSION_FILE).is_file())
    board = leaderboard(read_submissions(list(folders)))
    if not board["envs"]:
        raise PluginError(f"no verified submission under {board_dir}")
    return markdown_leaderboard(board)


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    if MARKER not in markdown:
        return markdown
    return markdown.replace(MARKER, render())
