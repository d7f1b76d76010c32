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
from typing import TYPE_CHECKING

from .registration import ENV_IDS, register_envs, register_when_gymnasium_loads

if TYPE_CHECKING:  # the lazily loaded names below, for the type checker
    from .linkage import Linkage as Linkage
    from .linkage import glasses as glasses
    from .linkage import random_linkage as random_linkage
    from .linkage import scissors as scissors
    from .linkage_env import LinkageEnv as LinkageEnv
    from .robot import ArmPhysics as ArmPhysics
    from .robot import default_robot as default_robot
    from .sensors import Disturbance as Disturbance
    from .sensors import SensorNoise as SensorNoise
    from .world import World as World
    from .world import WorldConfig as WorldConfig

register_when_gymnasium_loads()

_EXPORTS = {
    "Linkage": ".linkage", "glasses": ".linkage", "random_linkage": ".linkage",
    "scissors": ".linkage", "LinkageEnv": ".linkage_env", "ArmPhysics": ".robot",
    "default_robot": ".robot", "Disturbance": ".sensors", "SensorNoise": ".sensors",
    "World": ".world", "WorldConfig": ".world",
}

__all__ = ["ENV_IDS", "register_envs", *_EXPORTS]


def __getattr__(name: str) -> object:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
