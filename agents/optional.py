"""The optional ``train`` extra (stable-baselines3, torch): imported lazily, with a clear error."""

from __future__ import annotations

from types import ModuleType

INSTALL_HINT = 'pip install "kinexplore[train]"'


class MissingTrainExtra(ImportError):
    """stable-baselines3 or torch is not installed (the ``train`` extra); the command line
    reports it as one line."""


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
