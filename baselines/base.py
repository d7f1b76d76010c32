"""What every scripted agent shares: the public robot model, its own samples, its own estimate.

An agent is built from the *public* robot model only (``env.unwrapped.robot``: bases, link
lengths, forward kinematics) and acts on observations.  It never holds the environment, so
it cannot reach the hidden linkage: the harness constructs agents with
``AgentClass(robot, seed=...)`` and feeds them observations, nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..constants import N_JOINTS
from ..identification.kinematics import DualArmRobot
from .estimator import AgentEstimate, Estimator


@dataclass
class AgentReport:
    """An agent's answer: mobility m, hidden-joint count p, structure and constants (SI)."""

    mobility: int | None
    structure: str | None
    params: dict[str, float] = field(default_factory=dict)
    std: dict[str, float] = field(default_factory=dict)

    @property
    def p(self) -> int | None:
        return None if self.mobility is None else self.mobility - 1


def make_action(pas, move) -> dict[str, np.ndarray]:
    """An action of the environments' Dict space."""
    return {"pas": np.asarray(pas, dtype=np.int8).reshape(N_JOINTS),
            "move": np.clip(np.asarray(move, dtype=np.float32).reshape(N_JOINTS), -1.0, 1.0)}


def _unbatch(obs: dict) -> tuple[dict, bool]:
    """Accept one observation or a batch of one (as SB3's VecEnv gives)."""
    pos = np.asarray(obs["joint_pos"])
    if pos.ndim == 2:
        if pos.shape[0] != 1:
            raise ValueError("scripted agents are stateful: score them on one environment at a "
                             f"time (got a batch of {pos.shape[0]})")
        return {k: np.asarray(v)[0] for k, v in obs.items()}, True
    return obs, False


class ScriptedAgent:
    """Base class: records samples from each observation and keeps its own estimate.

    Subclasses implement :meth:`act` (one observation -> one action) and may override
    :meth:`reset`.  ``predict`` follows stable-baselines3's signature so that SB3's
    ``evaluate_policy`` and the harness drive every agent the same way.
    """

    name = "scripted"

    def __init__(self, robot: DualArmRobot, *, seed: int | None = None,
                 refit_every: int = 25) -> None:
        if not isinstance(robot, DualArmRobot):
            raise TypeError("agents are built from the public robot model (a DualArmRobot)")
        self.robot = robot
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.estimator = Estimator(robot, refit_every=refit_every)
        self.mobility: int | None = None
        self.steps = 0
        self.reset()

    # -- the SB3-style interface --------------------------------------------------------------

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Return ``(action, state)``; ``episode_start`` True (or [True]) resets the agent."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        obs, batched = _unbatch(observation)
        self.estimator.observe(obs)
        action = self.act(obs)
        self.steps += 1
        if batched:
            action = {k: v[None] for k, v in action.items()}
        return action, state

    def reset(self) -> None:
        self.estimator.reset()
        self.mobility = None
        self.steps = 0

    def act(self, obs: dict) -> dict[str, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- the answer ---------------------------------------------------------------------------

    def report(self) -> AgentReport:
        """The agent's current answer (refits its estimate if new samples came in)."""
        est: AgentEstimate | None = self.estimator.current(self.mobility, force=True)
        if est is None:
            return AgentReport(self.mobility, None)
        # An agent that never searched for the mobility answers with its structure's.
        mobility = self.mobility if self.mobility is not None else len(est.structure) + 1
        return AgentReport(mobility, est.structure, est.params, est.std)

    def current_estimate(self) -> AgentEstimate | None:
        """The estimate now, refitted at the agent's cadence (for error-against-steps traces)."""
        return self.estimator.current(self.mobility)
