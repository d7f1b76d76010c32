"""rl-zoo3 interop: the package's SB3 wrappers as an rl-zoo3 ``env_wrapper``, the shipped
hyperparameter file, and the reading of the run record rl-zoo3 saves beside a model, so that
``kinexplore evaluate`` scores the zip it produced.

rl-zoo3 writes a run as ``LOG/ALGO/ENV_N/ENV.zip`` (also ``best_model.zip`` and the
checkpoints there) with the record ``LOG/ALGO/ENV_N/ENV/args.yml`` (the command line: algorithm,
environment id, ``--env-kwargs``) and ``config.yml`` (the hyperparameters as used, with
``env_wrapper``).  A model is scorable when that record shows it was trained through
:func:`training_wrappers` alone, or on a flat id (``kinexplore/LinkageFlat-v0``, ...) with no
``env_wrapper`` at all: then its observation and action are the package's (a flat id gives the
training wrappers' spaces itself, with the environment's own reward and no shield).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from .train_config import RewardShaping
from .train_env import wrap_training_env

HYPERPARAMETERS = Path(__file__).resolve().parent / "configs" / "rl_zoo3_linkage_ppo.yml"
"""The shipped rl-zoo3 hyperparameter file (the PPO recipe of ``kinexplore/Linkage-v0`` for
every id and flat id), for ``-conf``."""

WRAPPER = f"{__name__}.training_wrappers"
"""The ``env_wrapper`` entry of a scorable rl-zoo3 run, as its hyperparameter file spells it."""

RECORD_FILES = ("args.yml", "config.yml")
"""The run record's files: the command line, and the hyperparameters as used."""
RECORD_PATTERN = f"*/{RECORD_FILES[0]}"
"""Where rl-zoo3 puts a run's record, relative to the folder of its model zips."""

ORDERED_DICT_TAG = "python/object/apply:collections.OrderedDict"
"""The YAML tag of the mappings rl-zoo3 dumps (``yaml.dump`` of an ``OrderedDict``)."""

ALGOS = ("a2c", "ddpg", "ppo", "sac", "td3")
"""rl-zoo3's algorithm names whose models stable-baselines3 itself loads and that act in a Box."""

UNSCORABLE_SETTINGS = ("normalize", "frame_stack", "vec_env_wrapper")
"""rl-zoo3 hyperparameters that change what the policy sees beyond :func:`training_wrappers`
(running observation statistics, stacked frames, a vector-env wrapper); the harness feeds the
policy the package's observation only."""


def training_wrappers(env: gym.Env, **shaping: Any) -> gym.Env:
    """:func:`~kinexplore.agents.training.train_env.wrap_training_env` as rl-zoo3's
    ``env_wrapper``, the keyword arguments being
    :class:`~kinexplore.agents.training.train_config.RewardShaping`'s."""
    return wrap_training_env(env, RewardShaping(**shaping))


class ZooRunError(ValueError):
    """An rl-zoo3 run record that is unreadable or shows a training ``kinexplore evaluate``
    cannot reproduce."""


def read_zoo_run(model_path: str | Path) -> dict[str, Any] | None:
    """What scoring the model at ``model_path`` needs from the rl-zoo3 run record beside it
    (``algo``, the ``observation`` layout, ``shield``, plus ``env`` and ``env_kwargs``), in the
    shape of the ``config.json`` that ``kinexplore train`` saves; None if there is no record;
    :class:`ZooRunError` if the record is unreadable or the run not scorable."""
    records = sorted(Path(model_path).parent.glob(RECORD_PATTERN))
    if not records:
        return None
    if len(records) > 1:
        raise ZooRunError(f"several rl-zoo3 run records beside it "
                          f"({', '.join(str(r.parent) for r in records)}); keep one per folder")
    folder = records[0].parent
    args, config = (_read_yaml(folder / name) for name in RECORD_FILES)
    algo = str(args.get("algo"))
    if algo not in ALGOS:
        raise ZooRunError(f"trained by rl-zoo3 with algorithm {algo!r}; scorable ones: "
                          f"{', '.join(ALGOS)}")
    env_id = args.get("env")
    if not isinstance(env_id, str):
        raise ZooRunError(f"{folder / RECORD_FILES[0]} names no environment")
    # rl-zoo3 trains on config.yml's env_kwargs if it has any (with --env-kwargs already
    # merged in), else on --env-kwargs alone
    env_kwargs = config.get("env_kwargs") or args.get("env_kwargs") or {}
    flat = is_flat(env_id, env_kwargs)
    shaping = _shaping_of(config, folder / RECORD_FILES[1], env_id if flat else None)
    return {"algo": algo, "observation": _observation_of(env_id, env_kwargs),
            "shield": shaping.shield, "env": env_id, "env_kwargs": env_kwargs,
            "trained_by": "rl-zoo3"}


def is_flat(env_id: str, env_kwargs: dict[str, Any]) -> bool:
    """Whether ``env_id`` made with ``env_kwargs`` is a flat variant (Box spaces already)."""
    spec = gym.registry.get(env_id)
    return bool(env_kwargs.get("flat") or (spec is not None and spec.kwargs.get("flat")))


def _shaping_of(config: dict[str, Any], where: Path, flat_id: str | None) -> RewardShaping:
    """The reward shaping of the run's one ``env_wrapper``, which must be :data:`WRAPPER`; on
    a flat id (``flat_id``), which has the spaces :data:`WRAPPER` gives, none at all (the
    environment's own reward, no shield)."""
    used = [name for name in UNSCORABLE_SETTINGS if config.get(name)]
    if used:
        raise ZooRunError(f"trained by rl-zoo3 with {', '.join(used)} ({where}); the policy "
                          f"can be scored only on the observation of {WRAPPER} alone")
    wrappers = config.get("env_wrapper")
    if flat_id is not None:
        if wrappers:
            raise ZooRunError(f"trained by rl-zoo3 on the flat {flat_id} with env_wrapper "
                              f"{wrappers!r} ({where}); a flat id has the package's Box spaces "
                              f"already, so scorable runs on one have no env_wrapper")
        return RewardShaping()
    wrappers = wrappers if isinstance(wrappers, list) else [wrappers]
    if len(wrappers) != 1:
        raise ZooRunError(f"trained by rl-zoo3 with the env_wrapper list {wrappers} ({where}); "
                          f"scorable runs use {WRAPPER} alone")
    entry = wrappers[0]
    name, kwargs = next(iter(entry.items())) if isinstance(entry, dict) and len(entry) == 1 \
        else (entry, {})
    if name != WRAPPER:
        raise ZooRunError(f"trained by rl-zoo3 with env_wrapper {entry!r} ({where}); scorable "
                          f"runs use {WRAPPER}, which applies the package's observation and "
                          f"action wrappers")
    try:
        return RewardShaping(**(kwargs or {}))
    except (TypeError, ValueError) as err:
        raise ZooRunError(f"bad {WRAPPER} arguments {kwargs!r} ({where}): {err}") from err


def _observation_of(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The Dict observation layout of the environment the run trained on."""
    from ...envs.linkage_env import linkage_env_of
    from .observation import dict_space_of

    try:
        env = gym.make(env_id, **env_kwargs)
    except (gym.error.Error, TypeError, ValueError) as err:
        raise ZooRunError(f"cannot make the run's environment {env_id} with {env_kwargs}: "
                          f"{err}") from err
    try:
        linkage_env_of(env)
        return dict_space_of(env)
    except TypeError as err:
        raise ZooRunError(f"the run's environment {env_id} is not a kinexplore one") from err
    finally:
        env.close()


def _read_yaml(path: Path) -> dict[str, Any]:
    """A record file as a dict: rl-zoo3 writes its mappings as ``OrderedDict`` objects, read
    here as plain dicts by a safe loader (no other Python object is constructed)."""
    try:
        import yaml
    except ImportError as err:
        raise ZooRunError("reading rl-zoo3's run record needs PyYAML (installed with "
                          "rl_zoo3)") from err

    class RecordLoader(yaml.SafeLoader):
        pass

    def ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
        (pairs,) = loader.construct_sequence(node, deep=True)
        return dict(pairs)

    RecordLoader.add_constructor(f"tag:yaml.org,2002:{ORDERED_DICT_TAG}", ordered_dict)
    try:
        values = yaml.load(path.read_text(), Loader=RecordLoader)
    except (OSError, yaml.YAMLError, TypeError, ValueError) as err:
        raise ZooRunError(f"cannot read rl-zoo3's {path}: {err}") from err
    if not isinstance(values, dict):
        raise ZooRunError(f"rl-zoo3's {path} holds no mapping")
    return values
