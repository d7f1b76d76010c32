"""Kinematic identification of planar chains from relative poses (numpy and scipy only).

Quick start::

    from kinexplore.identification import identify, select_structure
    result = identify(z, "R")             # z: (l, 3) relative poses x, y, phi
    result.params, result.std_dict         # constants by name and their standard deviations
    choice = select_structure(z)           # rigid, R, P, RR, RP, PR by BIC
"""

from .api import METHODS, identify
from .chain import DEFAULT_CANDIDATES, STRUCTURES, ChainModel, chain_model, display_name
from .kinematics import DualArmRobot, PlanarArm, relative_pose
from .method1 import fit_method1, method1_online
from .method2 import fit_joints, fit_method2
from .noise import NoiseModel
from .result import IdentificationResult
from .selection import SelectionResult, select_structure
from .uncertainty import IdentifiabilityWarning, cramer_rao_bound
from .validation import IdentificationError, samples_needed

__all__ = [
    "METHODS", "STRUCTURES", "DEFAULT_CANDIDATES", "ChainModel", "DualArmRobot",
    "IdentifiabilityWarning", "IdentificationError", "IdentificationResult", "NoiseModel",
    "PlanarArm", "SelectionResult", "chain_model", "cramer_rao_bound", "display_name",
    "fit_joints", "fit_method1", "fit_method2", "identify", "method1_online", "relative_pose",
    "samples_needed", "select_structure",
]
