"""What every scripted agent shares: the public robot model, its own pose samples, and the
environment's identification as the observation publishes it.

An agent is built from what an environment makes public only (``env.unwrapped.robot``: bases,
link lengths, forward kinematics, actuation and timing; ``env.unwrapped.candidates``) and acts
on observations.  It never holds the environment, so it cannot reach the hidden linkage: the
harness constructs agents with ``AgentClass(robot, seed=..., candidates=...)`` and feeds them
observations, nothing else.  Its generator ``rng`` draws from :func:`~.contract.agent_stream`
of its seed, a stream independent of the environment's.  The estimate an agent designs its
moves for is the environment's online identifier's, read from the observation
(:func:`read_belief`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..constants import N_JOINTS, PARAM_SLOTS
from ..envs.prior import PublicPrior
from ..identification.chain import DEFAULT_CANDIDATES, chain_model
from ..identification.kinematics import DualArmRobot
from ..identification.online import PoseSamples
from ..identification.se2 import FloatArray
from .contract import Action, Observation, agent_stream


@dataclass(frozen=True)
class ObservedBelief:
    """The identifier's top structure, its constants and their std (SI), as observed."""

    structure: str
    probability: float
    params: dict[str, float]
    std: dict[str, float]

    def x(self) -> FloatArray:
        return np.array([self.params[n] for n in chain_model(self.structure).param_names])


def read_belief(obs: Observation, candidates: tuple[str, ...]) -> ObservedBelief | None:
    """The belief the observation publishes, or None before the identifier's first fit."""
    probs = np.asarray(obs["structure_probs"], dtype=float)
    if probs.size != len(candidates):
        raise ValueError(f"the observation has {probs.size} structure probabilities, the "
                         f"agent was built for {len(candidates)} candidates")
    if np.allclose(probs, probs[0]):
        return None
    top = int(np.argmax(probs))
    structure = candidates[top]
    slots = dict(zip(PARAM_SLOTS, np.asarray(obs["estimate"], dtype=float), strict=True))
    stds = dict(zip(PARAM_SLOTS, np.asarray(obs["std"], dtype=float), strict=True))
    names = chain_model(structure).param_names
    return ObservedBelief(structure, float(probs[top]), {n: slots[n] for n in names},
                          {n: stds[n] for n in names})


def make_action(pas: ArrayLike, move: ArrayLike) -> Action:
    """An action of the environments' Dict space."""
    return {"pas": np.asarray(pas, dtype=np.int8).reshape(N_JOINTS),
            "move": np.clip(np.asarray(move, dtype=np.float32).reshape(N_JOINTS), -1.0, 1.0)}


def _unbatch(obs: Observation) -> tuple[Observation, bool]:
    """Accept one observation or a batch of one (as SB3's VecEnv gives)."""
    pos = np.asarray(obs["joint_pos"])
    if pos.ndim == 2:
        if pos.shape[0] != 1:
            raise ValueError("scripted agents are stateful: score them on one environment at a "
                             f"time (got a batch of {pos.shape[0]})")
        return {k: np.asarray(v)[0] for k, v in obs.items()}, True
    return obs, False


class ScriptedAgent:
    """Base class: implements the agent contract; ``samples`` holds the relative poses an agent
    that designs its moves records in :meth:`observe`.

    Subclasses implement :meth:`act` (one observation -> one action) and may override
    :meth:`reset`.  ``predict`` follows stable-baselines3's signature so that SB3's
    ``evaluate_policy`` and the harness drive every agent the same way.
    """

    name = "scripted"

    def __init__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = DEFAULT_CANDIDATES,
                 prior: PublicPrior | None = None) -> None:
        if not isinstance(robot, DualArmRobot):
            raise TypeError("agents are built from the public robot model (a DualArmRobot)")
        self.robot = robot
        self.candidates = tuple(candidates)
        self.prior = prior  # the environment's public distribution, when it is handed one
        self.seed = seed
        self.rng = np.random.default_rng(agent_stream(seed))  # never the environment's stream
        self.mobility: int | None = None
        self.steps = 0
        self.reset()

    def predict(self, observation: Observation, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Action, Any]:
        """Return ``(action, state)``; ``episode_start`` True (or [True]) resets the agent."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        obs, batched = _unbatch(observation)
        self.observe(obs)
        action = self.act(obs)
        self.steps += 1
        if batched:
            action = {k: v[None] for k, v in action.items()}
        return action, state

    def reset(self) -> None:
        self.samples = PoseSamples()
        self.mobility = None
        self.steps = 0

    def observe(self, obs: Observation) -> None:
        """Hook for agents that keep what they see (the information seeker keeps its poses)."""

    def found_mobility(self) -> int | None:
        return self.mobility

    def belief(self, obs: Observation) -> ObservedBelief | None:
        return read_belief(obs, self.candidates)

    def act(self, obs: Observation) -> Action:  # pragma: no cover - abstract
        raise NotImplementedError
