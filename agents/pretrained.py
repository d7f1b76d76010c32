"""Policies shipped with the package, scored by name like the scripted agents.

Each lives in ``agents/pretrained/<name>/`` as ``kinexplore train`` left it: ``model.zip`` and
the ``config.json`` it was trained with (the observation layout and shield that scoring needs),
with ``provenance.json`` beside them: the commit of the code that trained it, the training seed,
the training command, and how it was chosen among the sweep's runs; and its model card
(:data:`MODEL_CARD`: recipe, training, scores quoted from the records, intended use, licence).
``kinexplore evaluate --agent ppo-linkage`` loads one as it was trained (``ppo-linkage+shield``:
behind the safety shield, see :mod:`.names`), weights-only (:mod:`.weights`: nothing in the
file is unpickled); it needs the ``train`` extra (stable-baselines3 and torch).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .policies import LearnedAgentFactory, ModelFileError, learned_agent_factory

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
"""Where the shipped policies are (package data)."""

SHIPPED: tuple[str, ...] = ("ppo-linkage",)
"""The shipped policies (a folder of :data:`PRETRAINED_DIR` each)."""

PRETRAINED: dict[str, str] = {"ppo-linkage": "ppo-linkage"}
"""Agent names of the shipped policies, each by its folder: the policy as it was trained
(``ppo-linkage`` was trained without the shield; ``ppo-linkage+shield`` scores it behind it)."""


MODEL_CARD = "MODEL_CARD.md"
"""The model card beside each shipped policy's ``model.zip``."""


def pretrained_path(name: str) -> Path:
    """The ``model.zip`` of the shipped policy ``name`` (an agent name of :data:`PRETRAINED`);
    ModelFileError if it is not shipped."""
    if name not in PRETRAINED:
        raise ModelFileError(f"no shipped policy {name!r}; shipped: {', '.join(PRETRAINED)}")
    path = PRETRAINED_DIR / PRETRAINED[name] / "model.zip"
    if not path.is_file():
        raise ModelFileError(f"the shipped policy {name!r} is missing from this installation "
                             f"(expected {path.name} in its package data)")
    return path


def pretrained_agent_factory(name: str, shielded: bool | None = None) -> LearnedAgentFactory:
    """The harness factory of the shipped policy ``name`` (needs the ``train`` extra): as it
    was trained, or behind the shield if ``shielded``."""
    return learned_agent_factory(pretrained_path(name), shielded)


def provenance(name: str) -> dict[str, Any]:
    """Where the shipped policy ``name`` comes from (its ``provenance.json``)."""
    data = json.loads((pretrained_path(name).parent / "provenance.json").read_text())
    if not isinstance(data, dict):
        raise ModelFileError(f"the provenance of {name!r} is not a JSON object")
    return data


def model_card(name: str) -> str:
    """The model card of the shipped policy ``name`` (Markdown)."""
    return (pretrained_path(name).parent / MODEL_CARD).read_text()
