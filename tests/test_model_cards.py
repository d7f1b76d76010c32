"""Every shipped policy has a model card whose facts come from its own files and whose scores
are quoted line for line from committed records."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from kinexplore.agents import pretrained
from kinexplore.agents.names import SHIELD_SUFFIX
from kinexplore.agents.pretrained import SHIPPED, model_card, pretrained_path

ROOT = Path(__file__).resolve().parents[1]
LIMIT_RECORDS = sorted((ROOT / "benchmarks" / "results" / "limit").glob("*/table.txt"))
SECTIONS = ("## Recipe and training", "## Scores", "## Intended use", "## Licence")
QUOTE = re.compile(r"record `([^`]+)`[^`]*?```text\n(.*?)```", re.S | re.I)


def quotes(card: str) -> list[tuple[str, list[str]]]:
    """Each quoted block of ``card`` with the record it names (the last one before it)."""
    return [(path, block.splitlines()) for path, block in QUOTE.findall(card)]


@pytest.mark.parametrize("name", SHIPPED)
def test_the_card_has_every_section_and_the_facts_of_its_files(name):
    card = model_card(name)
    for section in SECTIONS:
        assert section in card, section
    record = pretrained.provenance(name)
    config = json.loads((pretrained_path(name).parent / "config.json").read_text())
    assert f"commit {record['commit']}" in card
    assert f"Training seed: {record['training_seed']}" in card
    assert f"{config['timesteps']:,} asked" in card
    assert "MIT" in card and "MIT" in (ROOT / "LICENSE").read_text()


@pytest.mark.parametrize("name", SHIPPED)
def test_every_quoted_line_is_in_the_record_it_names(name):
    quoted = quotes(model_card(name))
    assert quoted
    for path, lines in quoted:
        record = (ROOT / path).read_text().splitlines()
        for line in lines:
            assert line in record, f"{path}: {line!r}"


@pytest.mark.parametrize("name", SHIPPED)
def test_the_card_quotes_the_policy_on_every_test_record(name):
    """Both of the policy's rows (alone and behind the shield) of every record of the limit,
    so that a record added or taken again is a card to update."""
    assert LIMIT_RECORDS
    quoted = {path: lines for path, lines in quotes(model_card(name))}
    for table in LIMIT_RECORDS:
        path = str(table.relative_to(ROOT))
        assert path in quoted, path
        assert "test seeds" in quoted[path][0]  # the test split, as the record's first line says
        rows = [line.split()[0] for line in quoted[path]]
        assert {name, name + SHIELD_SUFFIX} <= set(rows), path
