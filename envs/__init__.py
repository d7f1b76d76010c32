"""Gymnasium environments: two planar arms exploring an unknown linkage (pymunk physics).

Importing this package registers ``kinexplore/Scissors-v0``, ``kinexplore/Glasses-v0`` and
``kinexplore/Linkage-v0``.
"""

from .linkage import Linkage, glasses, random_linkage, scissors
from .linkage_env import LinkageEnv
from .registration import ENV_IDS, register_envs
from .robot import ArmPhysics, default_robot
from .sensors import Disturbance, SensorNoise
from .world import World, WorldConfig

register_envs()

__all__ = [
    "ENV_IDS", "ArmPhysics", "Disturbance", "Linkage", "LinkageEnv", "SensorNoise", "World",
    "WorldConfig", "default_robot", "glasses", "random_linkage", "register_envs", "scissors",
]
