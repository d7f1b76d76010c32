"""Training configuration: defaults, a JSON recipe file, command-line overrides; saved beside
the model exactly as used."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from importlib.abc import Traversable

ALGOS = ("ppo", "sac")
VEC_ENVS = ("dummy", "subproc")

DEFAULT_HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "ppo": {"learning_rate": 3e-4, "n_steps": 512, "batch_size": 256, "n_epochs": 10,
            "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": [64, 64]}},
    "sac": {"learning_rate": 3e-4, "buffer_size": 200_000, "learning_starts": 1000,
            "batch_size": 256, "gamma": 0.99, "tau": 0.005, "train_freq": 1,
            "policy_kwargs": {"net_arch": [64, 64]}},
}


class ConfigError(ValueError):
    """A training configuration that cannot be used: an unreadable file, an unknown key, a
    value out of range, or a checkpoint that does not fit the run."""


@dataclass(frozen=True)
class RewardShaping:
    """Training-only reward terms and the shield, each computed from observations and the
    public robot model only (weights are non-negative; 0 switches a term off)."""

    information_weight: float = 0.0
    load_penalty_weight: float = 0.0
    load_penalty_start: float = 0.5
    excursion_weight: float = 0.0
    shield: bool = False

    def __post_init__(self) -> None:
        if min(self.information_weight, self.load_penalty_weight, self.excursion_weight) < 0:
            raise ValueError("reward weights must be non-negative")
        if not 0.0 <= self.load_penalty_start < 1.0:
            raise ValueError(f"load_penalty_start must be in [0, 1), got "
                             f"{self.load_penalty_start}")


@dataclass
class TrainConfig:
    """Everything a training run depends on (``hyperparameters`` go to the SB3 constructor).

    The policy is evaluated during training, and scored afterwards, on the environment it
    trains on: ``env`` with ``env_kwargs``, whose observation carries the one online
    identifier's posterior -- there is no second set of settings to drift apart.
    """

    algo: str = "ppo"
    env: str = "kinexplore/Scissors-v0"
    timesteps: int = 100_000
    seed: int = 0
    n_envs: int = 4
    vec_env: str = "dummy"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    information_weight: float = 0.0
    load_penalty_weight: float = 0.0
    load_penalty_start: float = 0.5
    excursion_weight: float = 0.0
    shield: bool = False
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 50_000
    eval_every: int = 25_000
    eval_episodes: int = 5
    eval_seed: int = 1000
    torch_threads: int = 1

    def validate(self) -> TrainConfig:
        if self.algo not in ALGOS:
            raise ConfigError(f"algo must be one of {', '.join(ALGOS)}, got {self.algo!r}")
        if self.vec_env not in VEC_ENVS:
            raise ConfigError(f"vec_env must be one of {', '.join(VEC_ENVS)}, got {self.vec_env!r}")
        for name in ("timesteps", "n_envs", "checkpoint_every", "eval_every", "torch_threads"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        try:
            self.shaping()
        except ValueError as err:
            raise ConfigError(str(err)) from err
        if self.eval_episodes < 0 or self.seed < 0 or self.eval_seed < 0:
            raise ConfigError("seeds and eval_episodes must be non-negative")
        return self

    def shaping(self) -> RewardShaping:
        """The training-only reward terms and the shield, passed whole to the env builder."""
        return RewardShaping(self.information_weight, self.load_penalty_weight,
                             self.load_penalty_start, self.excursion_weight, self.shield)

    def algo_kwargs(self) -> dict[str, Any]:
        """The SB3 constructor's keyword arguments: the algorithm's defaults, then the file's."""
        return {**DEFAULT_HYPERPARAMETERS[self.algo], **self.hyperparameters}

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["hyperparameters"] = self.algo_kwargs()  # the exact values, defaults included
        return d


RECIPE_SUFFIX = ".json"


def recipe_names() -> list[str]:
    """The training recipes shipped with the package (``agents/configs/*.json``), by name."""
    folder = resources.files(__package__) / "configs"
    return sorted(entry.name[:-len(RECIPE_SUFFIX)] for entry in folder.iterdir()
                  if entry.name.endswith(RECIPE_SUFFIX))


def resolve_recipe(name_or_path: str | Path) -> Path | Traversable:
    """An existing file as it is; otherwise the shipped recipe of that name (with or without
    ``.json``), whatever the working folder."""
    path = Path(name_or_path)
    if path.is_file() or len(path.parts) != 1:
        return path
    name = path.name[:-len(RECIPE_SUFFIX)] if path.name.endswith(RECIPE_SUFFIX) else path.name
    if name not in recipe_names():
        raise ConfigError(f"no config file {name_or_path} and no shipped recipe of that name; "
                       f"shipped recipes: {', '.join(recipe_names())}")
    return resources.files(__package__) / "configs" / f"{name}{RECIPE_SUFFIX}"


def load_config(path: str | Path | None, overrides: dict[str, Any]) -> TrainConfig:
    """Defaults, then the JSON file's keys (a file or a shipped recipe's name, see
    :func:`resolve_recipe`), then the non-None ``overrides``."""
    return config_from_values(read_config_file(path) if path is not None else {}, overrides)


def read_config_file(path: str | Path) -> dict[str, Any]:
    """A JSON recipe's keys (``_comment``-style keys left out) from a file or a shipped
    recipe's name; a clear error if unreadable."""
    try:
        values = json.loads(resolve_recipe(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ConfigError(f"cannot read config {path}: {err}") from err
    if not isinstance(values, dict):
        raise ConfigError(f"config {path} must hold a JSON object")
    return {k: v for k, v in values.items() if not k.startswith("_")}  # _comment keys


def config_from_values(values: dict[str, Any], overrides: dict[str, Any]) -> TrainConfig:
    """Defaults, then ``values`` (a recipe's keys, checked by name), then the non-None
    ``overrides``."""
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"unknown config keys: {', '.join(unknown)}")
    values = {**values, **{k: v for k, v in overrides.items() if v is not None}}
    try:
        return TrainConfig(**values).validate()
    except TypeError as err:  # a value of the wrong kind, e.g. a string where a number goes
        raise ConfigError(f"bad config value: {err}") from err


def read_saved_config(model_path: str | Path) -> dict[str, Any] | None:
    """The ``config.json`` saved beside a model (or beside its checkpoints folder)."""
    model_path = Path(model_path)
    for folder in (model_path.parent, model_path.parent.parent):
        candidate = folder / "config.json"
        if candidate.is_file():
            return json.loads(candidate.read_text())
    return None
