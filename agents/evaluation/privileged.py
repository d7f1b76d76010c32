"""Privileged agents: the one kind of agent the harness hands the environment itself.

An ordinary agent is built by an :class:`~kinexplore.baselines.contract.AgentFactory` from the
public robot model and sees only observations.  A privileged agent -- the oracle, the measured
limit of the benchmark -- reads the hidden object, so it is built by a
:class:`PrivilegedAgentFactory` from the unwrapped environment, and only the evaluation harness
calls one.  Every record of its episodes says ``privileged: true``; anything that would treat
it as an ordinary agent (the shield, an ordinary factory call, the default agent list) refuses
it through :func:`refuse_privileged`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, TypeGuard

from ..records import UserError

if TYPE_CHECKING:
    from ...baselines.contract import Agent
    from ...envs.linkage_env import LinkageEnv


ORACLE_NAME = "oracle"
"""The oracle's agent name (:mod:`kinexplore.agents.oracle`), here so that naming it costs no
import of the environment."""


class PrivilegedAgentError(UserError, TypeError):
    """A privileged agent was asked for where only an ordinary one may go (a user error, and a
    TypeError for library callers: the wrong kind of agent was passed)."""


class PrivilegedAgentFactory(Protocol):
    """Builds a privileged agent from the unwrapped environment (``privileged`` is True)."""

    privileged: bool

    def __call__(self, env: LinkageEnv, *, seed: int | None = None) -> Agent: ...


def is_privileged(factory: object) -> TypeGuard[PrivilegedAgentFactory]:
    """Whether ``factory`` builds a privileged agent (its ``privileged`` attribute is True)."""
    return getattr(factory, "privileged", False) is True


def refuse_privileged(factory: object, where: str) -> None:
    """Raise :class:`PrivilegedAgentError` if ``factory`` is privileged; ``where`` names what
    refuses it."""
    if is_privileged(factory):
        name = getattr(factory, "name", type(factory).__name__)
        raise PrivilegedAgentError(
            f"{name} is a privileged agent (it reads the hidden object): {where} takes "
            "ordinary agents only; the evaluation harness runs it when it is asked for by name")
