"""Every record under benchmarks/results/ names the committed code that produced it."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)


def _history_available() -> bool:
    if shutil.which("git") is None:
        return False
    inside = _git("rev-parse", "--is-inside-work-tree")
    if inside.returncode or inside.stdout.strip() != "true":
        return False
    return _git("rev-parse", "--is-shallow-repository").stdout.strip() == "false"


REPORTS = {"summary.json", "overall.json"}
"""Files written from other records' episodes (their stamps are those records')."""


def records() -> list[Path]:
    """Each record: a JSON file at the top of results/, a folder with its stamp.json, or else
    every JSON file in a folder, each with its stamp (``cleanrl/<run>.json``, the parts of a
    folder of environments ``limit/<env>/<part>.json``)."""
    files = sorted(RESULTS.glob("*.json"))
    folders: list[Path] = []
    for folder in sorted(p for p in RESULTS.iterdir() if p.is_dir()):
        parts = sorted(q for q in folder.rglob("*.json") if q.name not in REPORTS)
        if parts and not (folder / "stamp.json").exists():
            folders += parts
        else:
            folders.append(folder / "stamp.json")
    return files + folders


def stamp_of(path: Path) -> dict:
    """The stamp of a record: its ``stamp`` entry, or the record itself for flat ones."""
    if not path.exists():
        return {}
    payload = json.loads(path.read_text())
    stamp = payload.get("stamp", payload)
    return stamp if isinstance(stamp, dict) else {}


def test_every_record_folder_has_its_stamp():
    assert records(), "benchmarks/results/ holds no record"
    for path in records():
        if path.name == "stamp.json":
            assert path.exists(), f"{path.parent.name}/ has no stamp.json"


@pytest.mark.skipif(not _history_available(), reason="needs a full git checkout")
@pytest.mark.parametrize("path", records(), ids=lambda p: p.relative_to(RESULTS).as_posix())
def test_every_record_names_a_commit_of_this_history(path):
    stamp = stamp_of(path)
    commit = str(stamp.get("commit", ""))
    assert commit, f"{path.relative_to(RESULTS)} has no commit stamp"
    assert not commit.endswith("+changes") and not stamp.get("uncommitted_changes"), (
        f"{path.relative_to(RESULTS)} was taken on a tree with uncommitted changes ({commit})")
    found = _git("cat-file", "-e", f"{commit}^{{commit}}")
    assert found.returncode == 0, f"{path.relative_to(RESULTS)} names {commit}, no commit here"
