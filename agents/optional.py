"""The optional extras -- ``train`` (stable-baselines3, torch) and ``distributed`` (Ray) --
imported lazily, with a clear error naming the extra to install."""

from __future__ import annotations

from types import ModuleType

INSTALL_HINT = 'pip install "kinexplore[train]"'
DISTRIBUTED_HINT = 'pip install "kinexplore[distributed]"'


class MissingExtra(ImportError):
    """An optional extra is not installed; the command line reports it as one line."""


class MissingTrainExtra(MissingExtra):
    """stable-baselines3 or torch is not installed (the ``train`` extra)."""


class MissingDistributedExtra(MissingExtra):
    """Ray is not installed (the ``distributed`` extra)."""


def require_sb3() -> ModuleType:
    """Import and return ``stable_baselines3``; :class:`MissingTrainExtra` if it is missing."""
    try:
        import stable_baselines3
        import torch  # noqa: F401  (SB3 needs it; fail here with the same message)
    except ImportError as err:
        raise MissingTrainExtra(
            f"learned agents need the train extra ({err.name or 'stable_baselines3'} is not "
            f"installed): install torch for your platform, then {INSTALL_HINT}") from err
    return stable_baselines3


def require_ray() -> ModuleType:
    """Import and return ``ray``; :class:`MissingDistributedExtra` if it is missing."""
    try:
        import ray
    except ImportError as err:
        raise MissingDistributedExtra(
            f"--backend ray needs the distributed extra (ray is not installed): "
            f"{DISTRIBUTED_HINT}") from err
    return ray
