"""The agent contract: what the evaluation harness, the shield and training need of an agent.

stable-baselines3 states its policy contract as a ``Protocol`` (``PolicyPredictor``); this is
the same for exploration agents.  An agent is built by a factory from what an environment makes
public -- its robot model and its identifier's candidate structures -- and a seed of its own,
and acts on observations.

An agent's randomness comes from a stream independent of the environment's: the environment
draws the linkage from its reset seed's generator, ``SeedSequence(seed)``; an agent draws from
:func:`agent_stream`, the sequence spawned from its seed with the key :data:`AGENT_STREAM`.
The harness hands an agent :func:`agent_seed` of the episode seed, never the episode seed
itself, and a scripted agent draws from :func:`agent_stream` of whatever seed it is given, so
that even an agent built by hand with the episode's seed never replays the environment's
draws.  The same episode seed still gives the same episode.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..envs.prior import PublicPrior
from ..identification.kinematics import DualArmRobot

AGENT_STREAM = 0x6B6E_6167  # "knag": kinexplore agent
"""Spawn key of every agent's random stream: ``SeedSequence(seed, spawn_key=(AGENT_STREAM,))``
is a child sequence of the environment's ``SeedSequence(seed)``, whose state (and so every draw)
is independent of the parent's and of any child with another key."""

Observation = dict[str, np.ndarray]
Action = dict[str, np.ndarray]


class Agent(Protocol):
    """An exploration agent.

    ``predict`` follows stable-baselines3's signature: it returns ``(action, state)``, and a
    true ``episode_start`` (or ``[True]``) resets the agent.  ``reset`` forgets the episode.
    ``found_mobility`` is the chain's mobility m = p + 1 the agent determined by itself (the
    paper's section 3.2 search), or None if it did not search; the identification itself is
    the environment's.
    """

    def predict(self, observation: Observation, state: Any = None,
                episode_start: Any = None,
                deterministic: bool = True) -> tuple[Action, Any]: ...

    def reset(self) -> None: ...

    def found_mobility(self) -> int | None: ...


class AgentFactory(Protocol):
    """Builds an agent from the public robot model, a seed, the candidate structures the
    environment's identifier selects among and the environment's public prior (its
    distribution of objects and sensing, :class:`~kinexplore.envs.prior.PublicPrior`; never
    one object's draw) -- a scripted agent's class is one."""

    def __call__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = ...,
                 prior: PublicPrior | None = None) -> Agent: ...


def agent_stream(seed: int | None) -> np.random.SeedSequence:
    """The seed sequence an agent with ``seed`` draws from: spawned from ``seed`` with the key
    :data:`AGENT_STREAM`, independent of the environment's ``SeedSequence(seed)`` (fresh OS
    entropy when ``seed`` is None)."""
    return np.random.SeedSequence(seed, spawn_key=(AGENT_STREAM,))


def agent_seed(episode_seed: int) -> int:
    """The seed the harness gives an agent for the episode ``episode_seed``: the first 32-bit
    word of :func:`agent_stream`'s state (32 bits, the widest seed every random generator an
    agent may use accepts, numpy's legacy ``np.random.seed`` included)."""
    if episode_seed < 0:
        raise ValueError(f"an episode seed is non-negative, got {episode_seed}")
    return int(agent_stream(episode_seed).generate_state(1, np.uint32)[0])
