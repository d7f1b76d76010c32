"""Trained stable-baselines3 policies as agents of the evaluation harness.

A :class:`PolicyAgent` takes the environment's raw Dict observation, flattens and scales it as
the training environment did (:mod:`.observation`), asks the policy for its Box(8) action and
maps it back to the Dict action as :class:`~kinexplore.envs.wrappers.BoxActionWrapper` does.
Like every agent it is scored on the environment's own identification.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..baselines.contract import Action, Observation
from ..envs.prior import PublicPrior
from ..envs.wrappers import (
    ObservationScaler,
    box_action_space,
    box_to_dict,  # the training wrapper's own rule, re-exported
)
from ..identification.kinematics import DualArmRobot
from .optional import require_sb3
from .policy_classes import scored_policies
from .shield import ShieldedAgent
from .training.observation import rebuild_dict_space
from .training.train_config import read_saved_config
from .weights import (  # re-exported: the model file's errors and check belong to its reader
    SB3_ZIP_MEMBER,
    ModelFileError,
    UnsafeModelError,
    UnsafePickleWarning,
    WeightsOnlyModel,
    check_model_file,
    load_pickled,
    load_weights_only,
)

if TYPE_CHECKING:  # stable-baselines3 is the optional train extra, imported by require_sb3
    from typing import TypeAlias

    from gymnasium import spaces
    from stable_baselines3.common.base_class import BaseAlgorithm

    ScoredModel: TypeAlias = WeightsOnlyModel | BaseAlgorithm
    """A loaded model as scoring uses it (``predict``, ``observation_space``,
    ``set_random_seed``): read weights-only, or unpickled by SB3 on request."""

__all__ = ["SB3_ZIP_MEMBER", "LearnedAgentFactory", "ModelFileError", "PolicyAgent",
           "UnsafeModelError", "assumed_record", "box_to_dict", "check_model_file",
           "learned_agent_factory", "load_model", "make_policy_agent", "training_record"]


class PolicyAgent:
    """A policy (anything with SB3's ``predict``) driving the Dict-action environment."""

    def __init__(self, policy: Any, scaler: ObservationScaler) -> None:
        self.policy = policy
        self.scaler = scaler

    def reset(self) -> None:
        """Nothing to forget here: a recurrent policy's memory is the ``state`` its caller
        hands back to :meth:`predict`."""

    def found_mobility(self) -> int | None:
        """A policy does not search for the mobility on its own."""
        return None

    def predict(self, observation: Observation, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Action, Any]:
        """The policy's action and next ``state``; ``state`` and ``episode_start`` reach the
        policy as SB3's ``evaluate_policy`` passes them for one environment (a recurrent
        policy starts its memory afresh where ``episode_start`` is true)."""
        starts = None if episode_start is None else np.array([bool(np.any(episode_start))])
        action, state = self.policy.predict(self.scaler(observation), state=state,
                                            episode_start=starts, deterministic=deterministic)
        return box_to_dict(np.asarray(action).reshape(-1)), state


def make_policy_agent(policy: Any, scaler: ObservationScaler, robot: DualArmRobot,
                      shielded: bool = False) -> PolicyAgent | ShieldedAgent:
    """``shielded``: behind the safety :class:`~kinexplore.agents.shield.ShieldedAgent` (as the
    policy was trained), whose strain level is ``robot``'s."""
    agent = PolicyAgent(policy, scaler)
    return ShieldedAgent(agent, robot) if shielded else agent


def load_model(path: str | Path, observation_space: spaces.Box, algo: str | None = None,
               allow_pickle: bool = False) -> ScoredModel:
    """The SB3 model saved at ``path`` (of a policy class the harness plays faithfully,
    :data:`~.policy_classes.PLAYED_POLICY_CLASSES`; ``algo`` from its record, else read from
    its policy class), taking observations of ``observation_space`` (this package's own, from
    the model's training record): weights-only (:func:`~.weights.load_weights_only`: nothing is
    unpickled, a file that would run code is refused with
    :class:`~.weights.UnsafeModelError`), or with ``allow_pickle`` by SB3's own ``load``, which
    unpickles and warns (:func:`~.weights.load_pickled`)."""
    if allow_pickle:
        return load_pickled(path, observation_space, algo)
    return load_weights_only(path, observation_space, box_action_space(), algo)


def learned_agent_factory(path: str | Path, shielded: bool | None = None,
                          allow_pickle: bool = False) -> LearnedAgentFactory:
    """A harness factory ``f(robot, seed=..., candidates=...)`` for the model saved at ``path``
    (behind the shield if ``shielded``; by default as it was trained), loaded weights-only
    unless ``allow_pickle`` (:func:`load_model`).

    The model is loaded here, once, so that a bad file is reported before any episode runs
    (:class:`ModelFileError`); the observation layout and the shield come from the record
    saved beside the model (:func:`training_record`).
    The factory pickles without its loaded model, so parallel evaluation ships the path and
    every worker process loads the model once.
    """
    return LearnedAgentFactory(path, shielded, allow_pickle)


def training_record(path: Path) -> dict[str, Any]:
    """How the model at ``path`` was trained, as far as scoring it needs (``algo``, the
    ``observation`` layout, ``shield``): the ``config.json`` that ``kinexplore train`` saved
    beside it, else the run record rl-zoo3 saved there
    (:func:`~kinexplore.agents.training.zoo.read_zoo_run`), else the training env's defaults
    (:func:`assumed_record`)."""
    from .training.zoo import WRAPPER, ZooRunError, read_zoo_run

    try:
        config = read_saved_config(path)
    except (OSError, ValueError) as err:  # json.JSONDecodeError is a ValueError
        raise ModelFileError(f"cannot read the config.json beside {path}: {err}") from err
    if config is None:
        try:
            config = read_zoo_run(path)
        except ZooRunError as err:
            raise ModelFileError(f"{path}: {err}") from err
    if config is None:
        return assumed_record(path)
    if not isinstance(config, dict) or "observation" not in config:
        raise ModelFileError(f"the config.json beside {path} has no 'observation' entry: "
                             f"models must come from `kinexplore train`, from rl-zoo3 with "
                             f"the env_wrapper {WRAPPER}, or from SB3 on make_training_env's "
                             f"defaults with no config.json beside them")
    return config


DEFAULT_TRAINING_ENV = "kinexplore/Linkage-v0"
"""The environment whose observation layout a model with no record is assumed to have: every
id's, made without keyword arguments (the layout depends only on the candidate structures and
the torque limit, the same for all of them by default)."""


def assumed_record(path: Path) -> dict[str, Any]:
    """The record of a model saved with no ``config.json`` and no rl-zoo3 run beside it:
    :func:`~kinexplore.agents.training.train_env.make_training_env`'s defaults (the
    observation of :data:`DEFAULT_TRAINING_ENV`, no shield, a scored policy class), with
    ``assumed`` saying so in one line."""
    import gymnasium as gym

    from .training.observation import dict_space_of

    env = gym.make(DEFAULT_TRAINING_ENV)
    try:
        observation = dict_space_of(env)
    finally:
        env.close()
    return {"observation": observation, "shield": False, "assumed": (
        f"{path}: no config.json or rl-zoo3 run record beside it; assumed "
        f"make_training_env's defaults: the observation of {DEFAULT_TRAINING_ENV} made "
        f"without keyword arguments ({observation['n_candidates']} candidate structures, "
        f"efforts within {observation['max_effort']:g} N m), the Box(8) action, no shield, "
        f"a {scored_policies()} model")}


class LearnedAgentFactory:
    """The factory :func:`learned_agent_factory` returns (a class, so that it pickles)."""

    def __init__(self, path: str | Path, shielded: bool | None = None,
                 allow_pickle: bool = False) -> None:
        require_sb3()
        path = check_model_file(path)
        config = training_record(path)
        try:
            self.scaler = ObservationScaler(rebuild_dict_space(config["observation"]))
        except (KeyError, TypeError, ValueError) as err:
            raise ModelFileError(f"the config.json beside {path} has an unreadable "
                                 f"'observation' entry ({err})") from err
        self.path = str(path)
        self.config = config
        self.allow_pickle = allow_pickle
        """Whether the model is unpickled (SB3's own ``load``) instead of read weights-only."""
        self.shielded = bool(config.get("shield", False)) if shielded is None else shielded
        self.assumed: str | None = config.get("assumed")
        """What was assumed of a model saved without a record of its training (None: it has
        one)."""
        self._model: ScoredModel | None = None
        self._warned = False  # a copy in a worker: the opt-in was warned of where it was made
        self.model()  # a bad model is reported now, before any episode

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_model"] = None  # reloaded from the path where the factory is unpickled
        state["_warned"] = True
        return state

    def model(self) -> ScoredModel:
        """The loaded model (loaded and checked against the config on first use)."""
        if self._model is None:
            with warnings.catch_warnings():
                if self._warned:
                    warnings.simplefilter("ignore", UnsafePickleWarning)
                self._model = _load_cached(self.path, self.config, self.allow_pickle)
        return self._model

    def __call__(self, robot: DualArmRobot, *, seed: int | None = None,
                 candidates: tuple[str, ...] = (),
                 prior: PublicPrior | None = None) -> PolicyAgent | ShieldedAgent:
        model = self.model()
        if seed is not None:
            model.set_random_seed(int(seed))
        return make_policy_agent(model, self.scaler, robot, self.shielded)


MODELS_KEPT = 8
"""Loaded models a process keeps (a few MB each): a worker process that plays many episodes of
one model reads it once."""


def _load_cached(path: str, config: dict[str, Any], allow_pickle: bool) -> ScoredModel:
    observation = tuple(sorted(config["observation"].items()))
    return _load_version(str(Path(path).resolve()), Path(path).stat().st_mtime_ns,
                         config.get("algo"), observation, allow_pickle)


@functools.lru_cache(maxsize=MODELS_KEPT)
def _load_version(path: str, mtime_ns: int, algo: str | None,
                  observation: tuple[tuple[str, Any], ...], allow_pickle: bool) -> ScoredModel:
    """``load_model``, once per file version (``mtime_ns`` keys a rewritten file anew),
    observation layout and way of loading."""
    space = ObservationScaler(rebuild_dict_space(dict(observation))).space
    return load_model(path, space, algo, allow_pickle)
