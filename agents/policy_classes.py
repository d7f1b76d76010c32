"""The model classes the harness scores: the algorithms whose files it loads and the policy
classes it is known to play as they were trained.

The harness calls a policy's ``predict`` as SB3's ``evaluate_policy`` does for one environment:
the state it returned handed back at the next step, ``episode_start`` true at the first.  That
is all a feed-forward SB3 policy and sb3-contrib's recurrent one need; a policy of another class
(a subclass included) may need more -- action masks, stacked frames, another observation -- and
is refused rather than scored on what it was not trained on.
"""

from __future__ import annotations

import importlib
from typing import Any

from .optional import INSTALL_HINT, MissingTrainExtra

ALGORITHMS: dict[str, str] = {
    "ppo": "stable_baselines3.PPO",
    "sac": "stable_baselines3.SAC",
    "recurrentppo": "sb3_contrib.RecurrentPPO",
    "a2c": "stable_baselines3.A2C",
    "td3": "stable_baselines3.TD3",
    "ddpg": "stable_baselines3.DDPG",
}
"""The algorithms whose models are scored, by the name a training record gives (``algo``), with
the class that loads one when unpickling is allowed (rl-zoo3's runs name the last three)."""
POLICY_CLASSES: dict[str, str] = {
    "stable_baselines3.common.policies.ActorCriticPolicy": "ppo",
    "stable_baselines3.sac.policies.SACPolicy": "sac",
    "sb3_contrib.common.recurrent.policies.RecurrentActorCriticPolicy": "recurrentppo",
}
"""The policy classes a model read weights-only may name, by the algorithm that owns them:
each algorithm's ``MlpPolicy`` (RecurrentPPO's is ``MlpLstmPolicy``)."""
PLAYED_POLICY_CLASSES: frozenset[str] = frozenset({
    *POLICY_CLASSES, "stable_baselines3.td3.policies.TD3Policy"})
"""The policy classes the harness is known to play faithfully: those of
:data:`POLICY_CLASSES`, and TD3's and DDPG's, which only an unpickled model has."""


def algorithm_name(algo: str) -> str:
    """The class name of the algorithm ``algo`` (a key of :data:`ALGORITHMS`): ``PPO``,
    ``RecurrentPPO``."""
    return ALGORITHMS[algo].rpartition(".")[2]


def scored_policies() -> str:
    """The models read weights-only, in words: ``PPO, SAC or RecurrentPPO MlpPolicy``."""
    *most, last = [algorithm_name(algo) for algo in dict.fromkeys(POLICY_CLASSES.values())]
    return f"{', '.join(most)} or {last} MlpPolicy"


def qualified_name(cls: type) -> str:
    """``module.name`` of ``cls``, as a pickle names it."""
    return f"{cls.__module__}.{cls.__qualname__}"


def not_played(name: str) -> str:
    """Why a model of the policy class ``name`` is refused, in words."""
    return (f"its policy class {name} is not one the harness is known to play faithfully "
            f"({', '.join(sorted(PLAYED_POLICY_CLASSES))})")


def imported(name: str) -> Any:
    """The class ``module.name`` of :data:`POLICY_CLASSES` or :data:`ALGORITHMS`, imported by
    this package (never by a file); :class:`MissingTrainExtra` if its package is missing."""
    module, _, attribute = name.rpartition(".")
    try:
        return getattr(importlib.import_module(module), attribute)
    except ImportError as err:
        raise MissingTrainExtra(f"a model of {name} needs {err.name or module} (the train "
                                f"extra): {INSTALL_HINT}") from err
