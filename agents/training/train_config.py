"""Training configuration: one base (:meth:`TrainConfig.default_config`), a JSON recipe that
holds only the keys it changes (:func:`update_config`), command-line overrides; saved beside the
model in full, exactly as used."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..evaluation.parallel import cpu_count

if TYPE_CHECKING:
    from importlib.abc import Traversable

ALGOS = ("ppo", "sac")
AUTO = "auto"
"""``n_envs`` and ``vec_env`` chosen for the machine (:meth:`TrainConfig.resolved`)."""
VEC_ENVS = (AUTO, "dummy", "subproc", "native")

PPO_ROLLOUT = 2048
"""PPO's rollout, in steps over all envs, when a recipe leaves ``n_steps`` out: ``n_steps`` per
env is this over ``n_envs``, rounded up (512 on the 4 envs that trained the shipped model), so
that the rollout and the updates it gives stay the same whatever the number of envs.  A recipe
that sets ``n_steps`` sets it per env, SB3's meaning: its rollout grows with ``n_envs``."""

DEFAULT_HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "ppo": {"learning_rate": 3e-4, "batch_size": 256, "n_epochs": 10,
            "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": [64, 64]}},
    "sac": {"learning_rate": 3e-4, "buffer_size": 200_000, "learning_starts": 1000,
            "batch_size": 256, "gamma": 0.99, "tau": 0.005, "train_freq": 1,
            "policy_kwargs": {"net_arch": [64, 64]}},
}
"""The hyperparameters of the base config, per algorithm: what the package passes to the SB3
constructor when a recipe leaves them out (PPO's ``n_steps`` too, from :data:`PPO_ROLLOUT`)."""

Kinds = tuple[type, ...]
"""The JSON types a config value may take (``float`` takes whole numbers too; ``bool`` is never
a number)."""

Schema = dict[str, "Kinds | Schema"]
"""The keys a config mapping knows, each with its kinds, or the schema of a nested mapping that
a recipe merges key by key."""

NUMBER: Kinds = (float,)
"""A number (a JSON whole number too)."""
WHOLE: Kinds = (int,)
"""A whole number."""
FLAG: Kinds = (bool,)
"""true or false."""
NET_ARCH: Kinds = (list, dict)
"""SB3's ``net_arch``: the hidden layer sizes, ``[64, 64]``, or one list per network
(``{"pi": [...], "vf": [...]}`` for PPO, ``{"pi": [...], "qf": [...]}`` for SAC)."""

POLICY_KWARGS: dict[str, Schema] = {
    "ppo": {"net_arch": NET_ARCH, "log_std_init": NUMBER, "ortho_init": FLAG,
            "full_std": FLAG, "use_expln": FLAG, "share_features_extractor": FLAG},
    "sac": {"net_arch": NET_ARCH, "log_std_init": NUMBER, "use_expln": FLAG,
            "clip_mean": NUMBER, "n_critics": WHOLE, "share_features_extractor": FLAG},
}
"""The ``policy_kwargs`` a recipe may set: the JSON-valued arguments of SB3's MlpPolicy for
each algorithm (those it leaves out keep SB3's defaults)."""

HYPERPARAMETERS: dict[str, Schema] = {
    "ppo": {"learning_rate": NUMBER, "n_steps": WHOLE, "batch_size": WHOLE, "n_epochs": WHOLE,
            "gamma": NUMBER, "gae_lambda": NUMBER, "clip_range": NUMBER,
            "clip_range_vf": (float, type(None)), "normalize_advantage": FLAG,
            "ent_coef": NUMBER, "vf_coef": NUMBER, "max_grad_norm": NUMBER, "use_sde": FLAG,
            "sde_sample_freq": WHOLE, "target_kl": (float, type(None)),
            "stats_window_size": WHOLE, "policy_kwargs": POLICY_KWARGS["ppo"]},
    "sac": {"learning_rate": NUMBER, "buffer_size": WHOLE, "learning_starts": WHOLE,
            "batch_size": WHOLE, "tau": NUMBER, "gamma": NUMBER, "train_freq": WHOLE,
            "gradient_steps": WHOLE, "optimize_memory_usage": FLAG, "n_steps": WHOLE,
            "ent_coef": (float, str), "target_update_interval": WHOLE,
            "target_entropy": (float, str), "use_sde": FLAG, "sde_sample_freq": WHOLE,
            "use_sde_at_warmup": FLAG, "stats_window_size": WHOLE,
            "policy_kwargs": POLICY_KWARGS["sac"]},
}
"""The hyperparameters a recipe may set: the JSON-valued arguments of each SB3 constructor
(the base's, :data:`DEFAULT_HYPERPARAMETERS`, and those left at SB3's defaults)."""

KIND_NAMES = {bool: "true or false", int: "a whole number", float: "a number",
              str: "a string", list: "a list", dict: "a JSON object", type(None): "null"}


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

    ``n_envs`` ``"auto"`` is one env per usable core, and ``vec_env`` ``"auto"`` subprocesses
    for more than one env (else the env in this process); :meth:`resolved` makes them concrete,
    and the saved config holds what was used.
    """

    algo: str = "ppo"
    env: str = "kinexplore/Scissors-v0"
    timesteps: int = 100_000
    seed: int = 0
    n_envs: int | str = AUTO
    vec_env: str = AUTO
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

    @classmethod
    def default_config(cls, algo: str = "ppo") -> dict[str, Any]:
        """The base every recipe is a delta over: each field at its default, with ``algo``'s
        hyperparameters (:data:`DEFAULT_HYPERPARAMETERS`) in full."""
        check_choice("algo", algo, ALGOS)
        return {**asdict(cls()), "algo": algo,
                "hyperparameters": copy.deepcopy(DEFAULT_HYPERPARAMETERS[algo])}

    def validate(self) -> TrainConfig:
        from ...envs.registration import check_env_id

        check_choice("algo", self.algo, ALGOS)
        check_choice("vec_env", self.vec_env, VEC_ENVS)
        try:
            check_env_id(self.env)
        except ValueError as err:
            raise ConfigError(str(err)) from err
        n_envs = self.n_envs
        if n_envs != AUTO and (not isinstance(n_envs, int) or isinstance(n_envs, bool)
                               or n_envs < 1):
            raise ConfigError(f"n_envs must be {AUTO!r} or at least 1, got {self.n_envs!r}")
        self.algo_kwargs()  # the hyperparameters' keys and kinds
        for name in ("timesteps", "checkpoint_every", "eval_every", "torch_threads"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be at least 1, got {getattr(self, name)}")
        try:
            self.shaping()
        except ValueError as err:
            raise ConfigError(str(err)) from err
        if self.eval_episodes < 0 or self.seed < 0 or self.eval_seed < 0:
            raise ConfigError("seeds and eval_episodes must be non-negative")
        return self

    @property
    def dict_env(self) -> str:
        """The id the run makes: ``env``, or for a flat variant the id it flattens (the
        training environment flattens it as the variant does; the harness plays it)."""
        from ...envs.registration import dict_id

        return dict_id(self.env)

    def shaping(self) -> RewardShaping:
        """The training-only reward terms and the shield, passed whole to the env builder."""
        return RewardShaping(self.information_weight, self.load_penalty_weight,
                             self.load_penalty_start, self.excursion_weight, self.shield)

    def env_count(self, cores: int | None = None) -> int:
        """The number of training envs: ``n_envs``, or for ``"auto"`` ``cores`` (by default
        the cores this process may run on)."""
        if self.n_envs != AUTO:
            return int(self.n_envs)
        return cores if cores is not None else cpu_count()

    def resolved(self, cores: int | None = None) -> TrainConfig:
        """This config with ``n_envs``, ``vec_env`` and the hyperparameters as a run uses them:
        ``"auto"`` made concrete (``cores``: see :meth:`env_count`) and every hyperparameter
        stated, so that the saved config trains the same run on any machine."""
        n_envs = self.env_count(cores)
        vec_env = self.vec_env if self.vec_env != AUTO else "subproc" if n_envs > 1 else "dummy"
        concrete = dataclasses.replace(self, n_envs=n_envs, vec_env=vec_env)
        return dataclasses.replace(concrete, hyperparameters=concrete.algo_kwargs())

    def algo_kwargs(self) -> dict[str, Any]:
        """The SB3 constructor's keyword arguments: the algorithm's defaults with
        ``hyperparameters`` merged over them key by key (``policy_kwargs`` too); PPO's
        ``n_steps``, if not set, from :data:`PPO_ROLLOUT` over the envs."""
        kwargs = _merge(DEFAULT_HYPERPARAMETERS[self.algo], self.hyperparameters,
                        HYPERPARAMETERS[self.algo], "hyperparameters.")
        if self.algo == "ppo" and "n_steps" not in kwargs:
            kwargs["n_steps"] = math.ceil(PPO_ROLLOUT / self.env_count())
        return kwargs

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["hyperparameters"] = self.algo_kwargs()  # the exact values, defaults included
        return d


RECIPE_SUFFIX = ".json"


def recipe_names() -> list[str]:
    """The training recipes shipped with the package (``agents/training/configs/*.json``), by
    name."""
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


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    """:class:`ConfigError` unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def config_schema(algo: str) -> Schema:
    """The keys a recipe for ``algo`` knows, with their kinds: the fields of
    :class:`TrainConfig` (the kind of each default), ``hyperparameters`` nested."""
    schema: Schema = {name: (type(value),) for name, value in asdict(TrainConfig()).items()}
    schema["n_envs"] = (int, str)  # a number or "auto"
    schema["hyperparameters"] = HYPERPARAMETERS[algo]
    return schema


def update_config(config: dict[str, Any], delta: dict[str, Any]) -> dict[str, Any]:
    """``config`` (a full config, :meth:`TrainConfig.default_config`) with the keys of the
    recipe ``delta`` replacing its own; ``hyperparameters`` and their ``policy_kwargs`` are
    merged key by key.  A delta that changes ``algo`` starts from that algorithm's base
    hyperparameters.  :class:`ConfigError` (a ValueError) names an unknown key, with the known
    ones, or a value of the wrong kind."""
    algo = delta.get("algo", config["algo"])
    check_choice("algo", algo, ALGOS)
    if algo != config["algo"]:
        config = {**config, "algo": algo,
                  "hyperparameters": copy.deepcopy(DEFAULT_HYPERPARAMETERS[algo])}
    return _merge(config, delta, config_schema(algo), "")


def _merge(base: dict[str, Any], delta: dict[str, Any], schema: Schema,
           where: str) -> dict[str, Any]:
    """``base`` with ``delta`` over it, checked against ``schema``; ``where`` is the dotted
    path of the mapping (``hyperparameters.``) for the messages."""
    unknown = sorted(set(delta) - set(schema))
    if unknown:
        of = f" of {where.rstrip('.')}" if where else ""
        raise ConfigError(f"unknown config keys: {', '.join(where + k for k in unknown)}; "
                          f"known keys{of}: {', '.join(schema)}")
    merged = copy.deepcopy(base)
    for key, value in delta.items():
        kinds = schema[key]
        if isinstance(kinds, dict):
            if not isinstance(value, dict):
                raise ConfigError(f"config key {where}{key} must be {KIND_NAMES[dict]}, got "
                                  f"{value!r}")
            merged[key] = _merge(merged.get(key, {}), value, kinds, f"{where}{key}.")
            continue
        if not any(_is_kind(value, kind) for kind in kinds):
            raise ConfigError(f"config key {where}{key} must be "
                              f"{' or '.join(KIND_NAMES[k] for k in kinds)}, got {value!r}")
        merged[key] = copy.deepcopy(value)
    return merged


def _is_kind(value: object, kind: type) -> bool:
    if isinstance(value, bool):  # a JSON true is no number
        return kind is bool
    if kind is float:
        return isinstance(value, int | float)
    return isinstance(value, kind)


def load_config(path: str | Path | None, overrides: dict[str, Any]) -> TrainConfig:
    """The base config, then the JSON file's keys (a file or a shipped recipe's name, see
    :func:`resolve_recipe`), then the non-None ``overrides``."""
    return config_from_values(read_config_file(path) if path is not None else {}, overrides)


RECORD_KEYS = ("observation", "observation_scaling", "versions")
"""Keys that a run's saved ``config.json`` adds to its settings (``agents.train.run_record``):
what scoring the model needs and the versions that trained it.  A saved config read as a recipe
leaves them out, so that ``kinexplore train --config RUN/config.json`` trains that run again."""


def read_config_file(path: str | Path) -> dict[str, Any]:
    """A JSON recipe's keys (``_comment``-style keys and a saved run's :data:`RECORD_KEYS` left
    out) from a file or a shipped recipe's name; a clear error if unreadable."""
    try:
        values = json.loads(resolve_recipe(path).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ConfigError(f"cannot read config {path}: {err}") from err
    if not isinstance(values, dict):
        raise ConfigError(f"config {path} must hold a JSON object")
    return {k: v for k, v in values.items()
            if not k.startswith("_") and k not in RECORD_KEYS}


def config_from_values(values: dict[str, Any], overrides: dict[str, Any]) -> TrainConfig:
    """The base config (:meth:`TrainConfig.default_config`) updated with ``values`` (a recipe's
    keys, checked by name and kind, :func:`update_config`), then with the non-None
    ``overrides``."""
    delta = {**values, **{k: v for k, v in overrides.items() if v is not None}}
    return TrainConfig(**update_config(TrainConfig.default_config(), delta)).validate()


def read_saved_config(model_path: str | Path) -> dict[str, Any] | None:
    """The ``config.json`` saved beside a model (or beside its checkpoints folder)."""
    model_path = Path(model_path)
    for folder in (model_path.parent, model_path.parent.parent):
        candidate = folder / "config.json"
        if candidate.is_file():
            return json.loads(candidate.read_text())
    return None
