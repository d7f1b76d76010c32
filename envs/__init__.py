"""Gymnasium environments: two planar arms exploring an unknown linkage (pymunk physics).

Importing this package registers ``kinexplore/Scissors-v0``, ``kinexplore/Glasses-v0`` and
``kinexplore/Linkage-v0`` with Gymnasium: at once if Gymnasium is imported, else as soon as it
is (see :mod:`.registration`).  The registration names its entry point as a string, so the
physics (pymunk) and the environment modules load only when an environment is made or one of
the names below is first used: ``kinexplore identify`` and other library uses stay fast to
start and load neither Gymnasium nor pymunk.
"""

from __future__ import annotations

import importlib

from .registration import ENV_IDS, register_envs, register_when_gymnasium_loads

register_when_gymnasium_loads()

_EXPORTS = {
    "Linkage": ".linkage", "glasses": ".linkage", "random_linkage": ".linkage",
    "scissors": ".linkage", "LinkageEnv": ".linkage_env", "ArmPhysics": ".robot",
    "default_robot": ".robot", "Disturbance": ".sensors", "SensorNoise": ".sensors",
    "World": ".world", "WorldConfig": ".world",
}

__all__ = ["ENV_IDS", "register_envs", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
