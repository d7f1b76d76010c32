"""Agents by name: the one resolver behind ``kinexplore evaluate --agent``, the benchmarks and
the Python API.

A name is a scripted agent (:data:`~kinexplore.baselines.agents.SCRIPTED_AGENTS`), a shipped
policy (:data:`~.pretrained.PRETRAINED`) or the path of a trained model's ``.zip``; any of them
takes the suffix :data:`SHIELD_SUFFIX` to be scored behind the safety shield (:mod:`.shield`):
``random+shield``, ``info-seeking+shield``, ``ppo-linkage+shield``.  Without it an agent plays as
it is (a trained model as it was trained: a model trained behind the shield keeps it, and its
name gets the suffix).  Every shielded agent's name ends in the suffix, so that a record's rows
say which agents wore the shield.
"""

from __future__ import annotations

from pathlib import Path

from ..baselines.contract import AgentFactory
from .evaluation.privileged import ORACLE_NAME, PrivilegedAgentFactory, refuse_privileged
from .records import UserError

SHIELD_SUFFIX = "+shield"
"""Name suffix of an agent scored behind the safety shield."""


def is_shielded(factory: AgentFactory) -> bool:
    """Whether ``factory`` builds agents behind the safety shield."""
    return bool(getattr(factory, "shielded", False))


def known_names() -> tuple[str, ...]:
    """The scripted agents' and shipped policies' names (each also with the suffix)."""
    from ..baselines.agents import SCRIPTED_AGENTS
    from .pretrained import PRETRAINED

    return (*SCRIPTED_AGENTS, *PRETRAINED)


def agent_factory(name: str, allow_pickle: bool = False
                  ) -> tuple[str, AgentFactory | PrivilegedAgentFactory]:
    """The factory of the agent ``name`` and the name it is scored under (a model path's
    name is its file's stem, or its folder's for ``model.zip``; a shielded agent's ends in
    :data:`SHIELD_SUFFIX`).  The privileged oracle only by its name, never shielded.
    A model path is read weights-only unless ``allow_pickle`` (the shipped policies always
    are; :mod:`.weights`).  UserError for an unknown name or an unreadable or unsafe model."""
    from ..baselines.agents import SCRIPTED_AGENTS
    from .policies import ModelFileError, learned_agent_factory
    from .pretrained import PRETRAINED, pretrained_agent_factory
    from .shield import shielded_factory

    shield = name.endswith(SHIELD_SUFFIX)
    base = name.removesuffix(SHIELD_SUFFIX) if shield else name
    if base == ORACLE_NAME:
        from .oracle import ORACLE

        if shield:
            refuse_privileged(ORACLE, "the shield")  # the oracle plans within the true limits
        return name, ORACLE
    factory: AgentFactory
    if base in SCRIPTED_AGENTS:
        factory = shielded_factory(SCRIPTED_AGENTS[base]) if shield else SCRIPTED_AGENTS[base]
        return name, factory
    shipped = base in PRETRAINED
    if not shipped and Path(base).suffix != ".zip":
        raise UserError(f"unknown agent {name!r}; expected one of {', '.join(known_names())}, "
                        f"{ORACLE_NAME} (privileged) or a path to a model .zip, each "
                        f"optionally with {SHIELD_SUFFIX!r}")
    try:
        if shipped:
            factory = pretrained_agent_factory(base, shielded=True if shield else None)
        else:
            factory = learned_agent_factory(base, True if shield else None, allow_pickle)
    except ModelFileError as err:
        raise UserError(str(err)) from err
    path = Path(base)
    label = base if shipped else path.stem if path.stem != "model" else path.parent.name or "model"
    return label + (SHIELD_SUFFIX if is_shielded(factory) else ""), factory


def resolve_agents(names: list[str] | None, allow_pickle: bool = False
                   ) -> dict[str, AgentFactory | PrivilegedAgentFactory]:
    """Factories by the names they are scored under (:func:`agent_factory`, model paths
    unpickled only if ``allow_pickle``); the default is every scripted agent as it is.
    UserError if two different names are scored under one (two ``model.zip`` files in folders
    of one name)."""
    from ..baselines.agents import SCRIPTED_AGENTS

    if not names:
        return dict(SCRIPTED_AGENTS)
    out: dict[str, AgentFactory | PrivilegedAgentFactory] = {}
    given: dict[str, str] = {}
    for name in names:
        label, factory = agent_factory(name, allow_pickle)
        if given.setdefault(label, name) != name:
            raise UserError(f"agents {given[label]!r} and {name!r} would both be scored as "
                            f"{label!r}")
        out[label] = factory
    return out
