"""Agents by name: the one resolver behind ``kinexplore evaluate --agent``, the benchmarks and
the Python API.

A name is a scripted agent (:data:`~kinexplore.baselines.agents.SCRIPTED_AGENTS`), a shipped
policy (:data:`~.pretrained.PRETRAINED`), the path of a trained model's ``.zip`` or an entry
point ``module:callable`` (a factory of the agent contract); any of them
takes the suffix :data:`SHIELD_SUFFIX` to be scored behind the safety shield (:mod:`.shield`):
``random+shield``, ``info-seeking+shield``, ``ppo-linkage+shield``.  Without it an agent plays as
it is (a trained model as it was trained: a model trained behind the shield keeps it, and its
name gets the suffix).  Every shielded agent's name ends in the suffix, so that a record's rows
say which agents wore the shield.

An agent the package does not ship -- a model path or an entry point -- plays in its own
process (:mod:`.evaluation.isolated`): :func:`agent_factory` gives an
:class:`~.evaluation.isolated.isolated_factory` whose process resolves the name with
:func:`factory_in_process`; an entry point's module is imported there only, never here.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

from ..baselines.contract import AgentFactory
from .evaluation.privileged import ORACLE_NAME, PrivilegedAgentFactory, refuse_privileged
from .records import UserError

SHIELD_SUFFIX = "+shield"
"""Name suffix of an agent scored behind the safety shield."""
ENTRY_POINT = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
"""An entry point ``package.module:callable`` (as in packaging's entry points)."""


def is_entry_point(name: str) -> bool:
    """Whether ``name`` (without the shield suffix) is an entry point ``module:callable``."""
    return bool(ENTRY_POINT.match(name.removesuffix(SHIELD_SUFFIX)))


def load_entry_point(spec: str) -> AgentFactory:
    """Import ``module:callable`` and return the callable (in an agent's own process only:
    importing runs the module's code).  UserError if it cannot be imported or called."""
    module_name, _, attribute = spec.partition(":")
    try:
        target: object = importlib.import_module(module_name)
        for part in attribute.split("."):
            target = getattr(target, part)
    except (ImportError, AttributeError) as err:
        raise UserError(f"entry point {spec!r} cannot be loaded: {err}") from err
    if not callable(target):
        raise UserError(f"entry point {spec!r} is not callable")
    return target  # any callable may be a factory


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
    name is its file's stem, or its folder's for ``model.zip``; an entry point's, its
    callable's name; a shielded agent's ends in :data:`SHIELD_SUFFIX`).  A model path or an
    entry point gives an isolated factory (its agents play in their own process).  The
    privileged oracle only by its name, never shielded.  A model path is read weights-only
    unless ``allow_pickle`` (the shipped policies always are; :mod:`.weights`).  UserError for
    an unknown name or an unreadable or unsafe model."""
    return _resolve(name, isolate=True, allow_pickle=allow_pickle)


def factory_in_process(name: str, allow_pickle: bool = False) -> AgentFactory:
    """The factory of the ordinary agent ``name`` built in this process, whatever its kind: the
    resolver of an agent's own process (:mod:`.evaluation.isolated`).  UserError for the
    privileged oracle or an unknown name."""
    _, factory = _resolve(name, isolate=False, allow_pickle=allow_pickle)
    refuse_privileged(factory, "an agent's own process")
    return factory  # type: ignore[return-value]  # not privileged: refused above


def factory_in_process_unpickling(name: str) -> AgentFactory:
    """:func:`factory_in_process` with a model file unpickled: the ``allow_pickle`` opt-in,
    in the agent's own process."""
    return factory_in_process(name, allow_pickle=True)


def _resolve(name: str, isolate: bool, allow_pickle: bool = False
             ) -> tuple[str, AgentFactory | PrivilegedAgentFactory]:
    from ..baselines.agents import SCRIPTED_AGENTS
    from .evaluation.isolated import isolated_factory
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
    if is_entry_point(base):
        label = base.rpartition(":")[2].rpartition(".")[2] + (SHIELD_SUFFIX if shield else "")
        if isolate:
            return label, isolated_factory(name, factory_in_process, label=label,
                                           shielded=shield)
        entry = load_entry_point(base)
        return label, shielded_factory(entry) if shield else entry
    shipped = base in PRETRAINED
    if not shipped and Path(base).suffix != ".zip":
        raise UserError(f"unknown agent {name!r}; expected one of {', '.join(known_names())}, "
                        f"{ORACLE_NAME} (privileged), a path to a model .zip or an entry point "
                        "module:callable, each "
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
    label += SHIELD_SUFFIX if is_shielded(factory) else ""
    if isolate and not shipped:
        resolver = factory_in_process_unpickling if allow_pickle else factory_in_process
        return label, isolated_factory(name, resolver, label=label,
                                       shielded=is_shielded(factory),
                                       assumed=getattr(factory, "assumed", None))
    return label, factory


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
