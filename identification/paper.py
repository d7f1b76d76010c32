"""The paper's Tables I and II (Kumar, Yun, Bajcsy 1989) and their recomputation.

The printed relative poses are rounded to 1 cm and 0.01 deg.  One centimetre is too coarse for
the paper's online Method I, whose two-sample 4 x 4 step amplifies the rounding until it
diverges, so the reproduction also rebuilds the simulation's data at full precision: every
printed z3 is kept and the remaining free joint variables are fitted to the printed positions
on the stated true linkage.  Both the printed and the rebuilt data are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .chain import chain_model
from .method1 import method1_online
from .method2 import fit_joints, fit_method2, pose_residuals
from .result import IdentificationResult
from .se2 import FloatArray

DEG = np.pi / 180.0

# Table I: n, z1 (m), z2 (m), z3 (deg), then the paper's estimates a0, a1, theta0, theta2 (deg).
TABLE1 = np.array([
    [0, 0.07, -0.17, 43.60, 1.00, 1.00, 45.00, 120.00],
    [1, 0.07, -0.18, 45.43, 0.18, 0.13, 34.87, 132.40],
    [2, 0.08, -0.18, 47.10, 0.21, 0.17, -11.46, 217.02],
    [3, 0.08, -0.18, 46.58, 0.25, 0.20, 2.41, 165.86],
    [4, 0.07, -0.17, 44.17, 0.25, 0.24, -0.05, 183.39],
    [5, 0.06, -0.16, 40.15, 0.25, 0.25, 0.00, 179.90],
    [6, 0.04, -0.14, 34.90, 0.25, 0.25, 0.00, 180.00],
    [7, 0.03, -0.12, 28.89, 0.25, 0.25, 0.00, 180.00],
    [8, 0.02, -0.10, 22.64, 0.25, 0.25, 0.00, 180.00],
    [9, 0.01, -0.07, 16.60, 0.25, 0.25, 0.00, 180.00],
    [10, 0.00, -0.05, 11.06, 0.25, 0.25, 0.00, 180.00],
])
TABLE1_TRUTH = np.array([0.25, 0.25, 0.0, 180.0 * DEG])
TABLE1_GUESS = np.array([1.0, 1.0, 45.0 * DEG, 120.0 * DEG])

# Table II A: n, z1 (m), z2 (m), z3 (deg).
TABLE2_DATA = np.array([
    [0, 0.03, 0.46, -80.34],
    [1, 0.04, 0.42, -101.43],
    [2, 0.10, 0.40, -119.56],
    [3, 0.16, 0.37, -136.26],
    [4, 0.22, 0.35, -151.73],
    [5, 0.27, 0.32, -166.16],
    [6, 0.34, 0.29, -179.70],
    [7, 0.40, 0.26, -192.42],
    [8, 0.47, 0.20, -204.29],
    [9, 0.54, 0.08, -213.65],
    [10, 0.58, 0.04, -225.05],
])
# Table II B: iteration n, a0, a1, a2, theta0 (deg), theta3 (deg) as printed.
TABLE2_ESTIMATES = np.array([
    [1, 0.12, 0.37, 0.23, 9.27, 169.08], [2, 0.15, 0.33, 0.22, 3.54, 170.14],
    [3, 0.21, 0.28, 0.20, -0.91, 175.87], [4, 0.19, 0.30, 0.21, 0.71, 179.54],
    [5, 0.21, 0.28, 0.20, -0.55, 174.52], [6, 0.19, 0.30, 0.21, 0.32, -179.75],
    [7, 0.21, 0.28, 0.20, -0.10, 174.52], [8, 0.20, 0.30, 0.21, 0.04, -179.75],
    [9, 0.20, 0.28, 0.21, 0.10, 174.52], [10, 0.20, 0.30, 0.20, -0.10, -179.75],
    [11, 0.20, 0.30, 0.20, -0.07, 177.82], [12, 0.20, 0.30, 0.20, -0.03, 179.66],
    [13, 0.20, 0.30, 0.20, -0.01, 179.87], [14, 0.20, 0.30, 0.20, -0.00, 179.99],
    [15, 0.20, 0.30, 0.20, 0.00, 179.99], [16, 0.20, 0.30, 0.20, 0.00, 180.00],
    [17, 0.20, 0.30, 0.20, 0.00, 180.00], [18, 0.20, 0.30, 0.20, 0.00, 180.00],
    [19, 0.20, 0.30, 0.20, 0.00, 180.00], [20, 0.20, 0.30, 0.20, 0.00, 180.00],
])
TABLE2_TRUTH = np.array([0.2, 0.3, 0.2, 0.0, 180.0 * DEG])
TABLE2_GUESS = np.array([0.1, 0.4, 0.25, 10.0 * DEG, 160.0 * DEG])

ROUNDING_POSITION = 0.005  # m: half of the printed 0.01
ROUNDING_ANGLE = 0.005 * DEG  # rad: half of the printed 0.01 deg


def printed_poses(table: FloatArray) -> FloatArray:
    """(z1, z2, z3) of a table in SI units (m, m, rad)."""
    z = table[:, 1:4].copy()
    z[:, 2] *= DEG
    return z


def rebuild_on_truth(structure: str, truth: FloatArray, z: FloatArray) -> FloatArray:
    """Closest poses on the true linkage that keep every printed z3.

    The orientation closure fixes the sum of the revolute joint variables; any freedom left
    (one variable for two joints) is fitted to the printed position.
    """
    stiff_orientation = (1.0, 1.0, 1e6)  # weights: orientation held to the printed z3
    q = fit_joints(structure, truth, z, weights=stiff_orientation)
    rebuilt = chain_model(structure).predict(truth, q)
    rebuilt[:, 2] = z[:, 2]
    return rebuilt


@dataclass
class RowCheck:
    n: int
    position_error_m: float
    angle_error_rad: float
    consistent: bool


def check_rows(structure: str, truth: FloatArray, z: FloatArray) -> list[RowCheck]:
    """How well each printed pose fits the stated truth, against the printing's rounding.

    A row is inconsistent when no joint values bring the true linkage within 1.5 times the
    largest rounding error of the printed position (1.5 * sqrt(2) * 5 mm).
    """
    q = fit_joints(structure, truth, z)
    r = pose_residuals(chain_model(structure), truth, q, z)
    pos_err = np.hypot(r[:, 0], r[:, 1])
    limit = 1.5 * np.sqrt(2.0) * ROUNDING_POSITION
    return [RowCheck(i, float(pos_err[i]), float(abs(r[i, 2])), bool(pos_err[i] <= limit))
            for i in range(len(z))]


def reproduce_table1(rebuilt: bool = True) -> FloatArray:
    """Online Method I on Table I's poses from its initial guess: estimates for n = 1..10."""
    z = printed_poses(TABLE1)
    if rebuilt:
        z = rebuild_on_truth("R", TABLE1_TRUTH, z)
    return method1_online(z, "R", x0=TABLE1_GUESS)


def reproduce_table2(rebuilt: bool = True, rows: list[int] | None = None,
                     max_iter: int = 50) -> IdentificationResult:
    """Method II (Gauss-Newton, as in the paper) on Table II's poses from its initial guess."""
    z = printed_poses(TABLE2_DATA)
    if rebuilt:
        z = rebuild_on_truth("RR", TABLE2_TRUTH, z)
    if rows is not None:
        z = z[rows]
    return fit_method2(z, "RR", x0=TABLE2_GUESS, algorithm="gn", max_iter=max_iter, warn=False)
