"""The scripted agents: the paper's procedures, a stronger information-seeking explorer, and
random exploration as the floor."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..constants import N_JOINTS
from ..envs.prior import PublicPrior
from ..identification.chain import DEFAULT_CANDIDATES
from ..identification.kinematics import DualArmRobot
from .base import ScriptedAgent, make_action
from .mobility import MobilitySearch
from .motion import govern, pas_mask
from .trajectories import PaperTrajectory

Explorer = Callable[[dict], dict[str, np.ndarray]]
"""The exploration sub-policy after the mobility search: one observation -> one action."""


class MobilitySearchAgent(ScriptedAgent):
    """Section 3.2's mobility search; afterwards it holds the chain with the PAS it found.

    What the identifier learns from the search's small motions alone is the floor for what
    the mobility search tells by itself.
    """

    name = "mobility-search"

    def __init__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = DEFAULT_CANDIDATES,
                 prior: PublicPrior | None = None, **search: Any) -> None:
        self._search_options = search
        super().__init__(robot, seed=seed, candidates=candidates, prior=prior)

    def reset(self) -> None:
        super().reset()
        self.search = MobilitySearch(self.robot.actuation, **self._search_options)
        self.explorer: Explorer | None = None
        self.exploration_start: int | None = None  # step at which the search ended

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        if not self.search.done:
            action = self.search.act(obs)
            if action is not None:
                return action
        if self.explorer is None:
            mobility, pas = self.search.result, self.search.pas
            if mobility is None or pas is None:  # pragma: no cover - the search sets both
                raise RuntimeError("the mobility search ended without a mobility")
            self.mobility = mobility
            self.exploration_start = self.steps
            self.explorer = self.make_explorer(mobility, pas)
        return govern(self.explorer(obs), obs)

    def make_explorer(self, mobility: int, joints: tuple[int, ...]) -> Explorer:
        pas = pas_mask(joints)
        return lambda obs: make_action(pas, np.zeros(N_JOINTS))


class PaperCircleAgent(MobilitySearchAgent):
    """Mobility search, then Example 1's exploration: arm 1 circles, arm 2 complies."""

    name = "paper-circle"
    kind = "circle"

    def make_explorer(self, mobility: int, joints: tuple[int, ...]) -> Explorer:
        return PaperTrajectory(self.robot, mobility, joints, kind=self.kind).act


class PaperLineAgent(PaperCircleAgent):
    """Mobility search, then Example 2's exploration: arm 1 on a line, arm 2's shoulder held."""

    name = "paper-line"
    kind = "line"


class PaperPipelineAgent(PaperCircleAgent):
    """The paper's full pipeline: mobility search, then the trajectory of the matching example
    (Example 1's circle for one joint or none, Example 2's line for two), then identification
    (Method I where the joint variables can be eliminated, Method II otherwise, with structure
    selection for the joint types)."""

    name = "paper-pipeline"

    def make_explorer(self, mobility: int, joints: tuple[int, ...]) -> Explorer:
        kind = "line" if mobility >= 3 else "circle"
        return PaperTrajectory(self.robot, mobility, joints, kind=kind).act


class InformationSeekingAgent(ScriptedAgent):
    """Compliant excitation with the partition chosen by observed information gain
    (:mod:`.info_seeking`): no mobility search; the mobility found is the belief's top
    structure's joints plus one."""

    name = "info-seeking"

    def reset(self) -> None:
        super().reset()
        from .info_seeking import CompliantExplorer

        friction = self.prior is not None and self.prior.dynamics.friction is not None
        self.explorer = CompliantExplorer(self.robot, press=friction)

    def act(self, obs: dict) -> dict[str, np.ndarray]:
        belief = self.belief(obs)
        if belief is not None:
            self.mobility = len(belief.structure) + 1
        return self.explorer.act(obs, belief)


def _registry() -> dict[str, type[ScriptedAgent]]:
    from .info_gain import InfoGainAgent
    from .random_agent import RandomAgent

    return {cls.name: cls for cls in (PaperPipelineAgent, PaperCircleAgent, PaperLineAgent,
                                      InformationSeekingAgent, InfoGainAgent,
                                      MobilitySearchAgent, RandomAgent)}


SCRIPTED_AGENTS = _registry()
"""Every scripted agent by name."""
