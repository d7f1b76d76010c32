"""The agent contract: what the evaluation harness, the shield and training need of an agent.

stable-baselines3 states its policy contract as a ``Protocol`` (``PolicyPredictor``); this is
the same for exploration agents.  An agent is built by a factory from what an environment makes
public -- its robot model and its identifier's candidate structures -- and acts on observations.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from ..identification.kinematics import DualArmRobot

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
    """Builds an agent from the public robot model, a seed and the candidate structures the
    environment's identifier selects among (a scripted agent's class is one)."""

    def __call__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = ...) -> Agent: ...
