"""An information bound: the fewest steps after which any agent, privileged or not, can have
the environment's identifier claim a confident identification of one object.

The claim (:func:`~kinexplore.identification.scoring.is_confident`) needs every constant's
reported std at most ``STD_FRACTION`` of its tolerance t_i.  The reported std
(:func:`~kinexplore.identification.online.claim.reported_std`) is at least the noise-only std
combined with the model-error floor f_i, so the noise-only std must be at most
tau_i = sqrt((STD_FRACTION t_i)^2 - f_i^2).  The noise-only variance is
[(sum_l J_l + L)^-1]_ii, where J_l is the information one kept sample adds (the bank's
per-sample Schur complement, its joint variables eliminated) and L the bank's prior.  For any
vector u with u_i = 1, Cauchy-Schwarz gives [(sum_l J_l + L)^-1]_ii >= 1 / (sum_l u'J_l u +
u'L u), so a claim needs sum_l u'J_l u >= 1 / tau_i^2 - u'L u.

A sample is kept at most once a step, the reset keeps the first, and no claim comes before
``MIN_SAMPLES`` are kept.  The sample of any step may be anywhere on the closed chain's
configurations (the object's joints within their stops, both arms holding it): how far the
arms can travel in s steps is not assumed (:data:`SPEED_ALLOWANCE`), since a servo catching up
its lag or a joint the chain drags can outrun its command.  With m(u) the largest u'J u there
(times :data:`INFORMATION_MARGIN`), the information after S steps is at most S m(u), and the
bound is the first S at which that reaches 1 / tau_i^2 - u'L u, for the worst constant.
Every u gives a valid bound; the u tried are the c-optimal designs of the configurations
(linear programmes; of those within each radius of :data:`DESIGN_STEPS` where travel is
bounded), and the largest bound is kept.

The probability threshold adds nothing: at ``MIN_SAMPLES`` samples every richer rival's
complexity penalty already exceeds the 2 ln(99) the threshold needs.  The friction tiers'
breakaway evidence, which can only delay a claim, is left out (the bound stays valid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linprog

from ...envs.linkage import Linkage
from ...envs.robot import POSE_NOISE_FLOOR
from ...identification.chain import chain_model
from ...identification.kinematics import DualArmRobot
from ...identification.online.layout import Layout
from ...identification.online.samples import MIN_SAMPLES
from ...identification.scoring import STD_FRACTION, tolerances
from ...identification.se2 import FloatArray, wrap_angle

if TYPE_CHECKING:
    from ...envs.linkage_env import LinkageEnv

SPEED_ALLOWANCE = math.inf
"""How many times a step's commanded travel (top speed times control period) an arm joint may
have moved from the start per step elapsed: unbounded, so that the bound assumes nothing of the
arms' speed: a joint can outrun its command for a step (a servo catching up its lag, a
secondary joint the chain drags), and no measurement of how far it can is a proof.  A finite
allowance would raise the bound where the start is far from the most informative poses."""

INFORMATION_MARGIN = 1.25
"""Factor on the largest information of a sample: the identifier evaluates a sample's
information at its estimate (within a tolerance of the truth at a right claim) and the
measured arm joints, not at the truth and the exact closure, and the grid of configurations
only samples the continuum."""

JOINT_POINTS = {1: 121, 2: 17}
"""Grid points per object joint across its stops, by the object's number of joints."""

HEADING_POINTS = 240
"""Grid points of arm 1's end-effector heading over the full turn (1.5 deg apart)."""

DESIGN_STEPS = (12, 48, 192, 768)
"""Radii (in steps) whose configurations give the c-optimal designs u is taken from."""

DESIGN_POINTS = 2000
"""Configurations at most in each design's linear programme (a seeded subsample)."""

HORIZON = 5000
"""Steps beyond which the bound is reported as out of reach (None)."""

FINITE_DIFFERENCE = 1e-6
"""Step (rad) of the central differences of the arms' relative pose."""


@dataclass(frozen=True)
class StepBound:
    """The bound for one object: ``steps`` (None beyond :data:`HORIZON`), the least that the
    kept samples alone allow (``sample_steps``), each constant's own bound (None beyond the
    horizon) and the number of grid configurations it was computed on."""

    structure: str
    steps: int | None
    sample_steps: int
    constant_steps: dict[str, int | None]
    configurations: int


def reachable_configurations(robot: DualArmRobot, linkage: Linkage
                             ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Object joints (l, p), arm joints (l, 4) and the grid spacing (l,) in arm joints (rad) of
    a grid of the closed chain's configurations: the object's joints on a grid within their
    stops, arm 1's end-effector heading on a grid over the full turn, and both elbow branches
    of arm 1 (arm 2's elbow then follows); configurations out of the arms' reach are left out.
    The spacing of a configuration is its largest arm-joint distance to a grid neighbour."""
    p = linkage.p
    grids = [np.linspace(lo, hi, JOINT_POINTS[p]) for lo, hi in linkage.joint_limits]
    heading = np.linspace(-math.pi, math.pi, HEADING_POINTS, endpoint=False)
    mesh = np.meshgrid(*grids, heading, np.array([1.0, -1.0]), indexing="ij")
    shape = mesh[0].shape
    q = np.stack(mesh[:p], axis=-1).reshape(-1, p) if p else np.zeros((mesh[0].size, 0))
    phi1, branch = mesh[p].reshape(-1), mesh[p + 1].reshape(-1)
    z = chain_model(linkage.structure).predict(linkage.x, q)
    (x1, y1, h1), (x2, y2, h2) = robot.bases
    (l11, l12), (l21, l22) = robot.link_lengths
    # Arm 2's hand is arm 1's composed with z; arm 1's wrist and arm 2's follow from the
    # headings, and the two upper arms close the loop between them: l11 u(t1) - l21 u(t2) = c.
    phi2 = phi1 + z[:, 2]
    c1, s1 = np.cos(phi1), np.sin(phi1)
    cx = x2 + l22 * np.cos(phi2) - x1 - l12 * c1 - (c1 * z[:, 0] - s1 * z[:, 1])
    cy = y2 + l22 * np.sin(phi2) - y1 - l12 * s1 - (s1 * z[:, 0] + c1 * z[:, 1])
    d = np.hypot(cx, cy)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_b = (l11**2 + d**2 - l21**2) / (2.0 * l11 * d)
    reach = np.abs(cos_b) <= 1.0
    t1 = np.arctan2(cy, cx) + branch * np.arccos(np.clip(cos_b, -1.0, 1.0))
    t2 = np.arctan2(l11 * np.sin(t1) - cy, l11 * np.cos(t1) - cx)
    arm = wrap_angle(np.stack([t1 - h1, phi1 - t1, t2 - h2, phi2 - t2], axis=-1))
    arm[~reach] = np.nan
    spacing = np.zeros(len(arm))
    grid = arm.reshape(*shape, 4)
    for axis in range(len(shape) - 1):  # the object's joints and the heading (not the branch)
        step = np.abs(wrap_angle(np.diff(grid, axis=axis))).max(axis=-1)
        pad = [(0, 0)] * len(shape)
        for side in ((1, 0), (0, 1)):
            pad[axis] = side
            spacing = np.fmax(spacing, np.pad(step, pad, constant_values=np.nan).reshape(-1))
    return q[reach], arm[reach], spacing[reach]


def pose_jacobians(robot: DualArmRobot, arm: FloatArray) -> FloatArray:
    """dz/d(arm joints) (l, 3, 4) of the arms' relative pose, by central differences."""
    out = np.empty((len(arm), 3, 4))
    for j in range(4):
        step = np.zeros(4)
        step[j] = FINITE_DIFFERENCE
        diff = robot.relative_pose(arm + step) - robot.relative_pose(arm - step)
        diff[:, 2] = wrap_angle(diff[:, 2])
        out[:, :, j] = diff / (2.0 * FINITE_DIFFERENCE)
    return out


def sample_factors(robot: DualArmRobot, linkage: Linkage, q: FloatArray, arm: FloatArray,
                   encoder_std: float) -> FloatArray:
    """G (l, 3, k) per configuration with G'G the information one sample there adds about the
    constants: dz/dx whitened by the pose covariance the environment passes (the encoder noise
    through the arms, plus ``POSE_NOISE_FLOOR``) and projected off the joint variables."""
    _, a, b = chain_model(linkage.structure).evaluate_planes(linkage.x,
                                                             np.ascontiguousarray(q.T))
    jac = pose_jacobians(robot, arm)
    cov = encoder_std**2 * jac @ jac.transpose(0, 2, 1) + POSE_NOISE_FLOOR**2 * np.eye(3)
    whiten = np.linalg.inv(np.linalg.cholesky(cov))
    aw = np.einsum("lmn,knl->lmk", whiten, a)
    bw = np.einsum("lmn,knl->lmk", whiten, b)
    if linkage.p:
        bt = bw.transpose(0, 2, 1)
        aw = aw - bw @ np.linalg.solve(bt @ bw, bt @ aw)
    return aw


def _design(factors: FloatArray, i: int, rng: np.random.Generator) -> FloatArray:
    """u with u_i = 1 minimizing the largest |g u| over the rows g of ``factors`` (a seeded
    subsample of at most :data:`DESIGN_POINTS` configurations): a linear programme."""
    if len(factors) > DESIGN_POINTS:
        factors = factors[rng.choice(len(factors), DESIGN_POINTS, replace=False)]
    rows = factors.reshape(-1, factors.shape[-1])
    k = rows.shape[1]
    ones = np.ones((len(rows), 1))
    a_ub = np.vstack([np.hstack([rows, -ones]), np.hstack([-rows, -ones])])
    a_eq = np.zeros((1, k + 1))
    a_eq[0, i] = 1.0
    cost = np.zeros(k + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=a_ub, b_ub=np.zeros(len(a_ub)), A_eq=a_eq, b_eq=[1.0],
                  bounds=[(None, None)] * k + [(0.0, None)], method="highs")
    if not res.success:
        return a_eq[0, :k]
    return np.asarray(res.x[:k], dtype=float)


def _first_step(information: FloatArray, reach: FloatArray, need: float) -> int | None:
    """The first step S whose summed best information sum_{s<=S} m_s reaches ``need``, where
    m_s is the largest of ``information`` (sorted by ``reach``, the step from which each
    configuration can be reached) over the configurations reachable by step s."""
    steps = np.arange(HORIZON + 1)
    within = np.searchsorted(reach, steps, side="right")
    best = np.maximum.accumulate(information)
    per_step = np.where(within > 0, best[np.maximum(within - 1, 0)], 0.0)
    hit = np.flatnonzero(np.cumsum(per_step) * INFORMATION_MARGIN >= need)
    return int(hit[0]) if hit.size else None


def step_bound(robot: DualArmRobot, linkage: Linkage, start: FloatArray, encoder_std: float,
               model_error: tuple[float, float]) -> StepBound:
    """The bound (see the module docstring) for ``linkage`` held by ``robot`` from the arm
    joints ``start`` (4,) (rad), with encoders of std ``encoder_std`` (rad) and the
    identifier's ``model_error`` floor (length m, angle rad)."""
    start = np.asarray(start, dtype=float).reshape(-1)
    if start.shape != (4,) or not np.all(np.isfinite(start)):
        raise ValueError(f"start must be 4 finite arm joint positions, got {start}")
    if not (math.isfinite(encoder_std) and encoder_std > 0):
        raise ValueError(f"encoder_std must be positive, got {encoder_std}")
    if len(model_error) != 2 or not all(math.isfinite(e) and e >= 0 for e in model_error):
        raise ValueError(f"model_error must be (length, angle) >= 0, got {model_error}")
    model = chain_model(linkage.structure)
    sample_steps = MIN_SAMPLES - 1
    actuation = robot.actuation
    travel = actuation.max_speed * actuation.control_period * SPEED_ALLOWANCE
    q, arm, spacing = reachable_configurations(robot, linkage)
    # The step from which each configuration is reachable, less half the grid's median spacing
    # (a configuration between grid points counts as reachable no later than its neighbours;
    # the median leaves out the few near the arms' reach, where the elbow's angle runs fast).
    distance = np.abs(wrap_angle(arm - start)).max(axis=1)
    reach = np.maximum(distance - 0.5 * float(np.nanmedian(spacing)), 0.0) / travel
    order = np.argsort(reach)
    reach, q, arm = reach[order], q[order], arm[order]
    factors = sample_factors(robot, linkage, q, arm, encoder_std)
    layout = Layout((linkage.structure,))
    prior = layout.prior[0][layout.param_slots[0]]
    floor = np.where(model.angle_params, model_error[1], model_error[0])
    tau2 = (STD_FRACTION * tolerances(model)) ** 2 - floor**2
    rng = np.random.default_rng(0)
    constant_steps: dict[str, int | None] = {}
    for i, name in enumerate(model.param_names):
        if tau2[i] <= 0:
            constant_steps[name] = None
            continue
        worst: int | None = 0
        tried = set()
        for radius in DESIGN_STEPS:
            count = int(np.searchsorted(reach, radius, side="right"))
            if not count or count in tried:  # no configuration, or the same ones again
                continue
            tried.add(count)
            near = factors[:count]
            u = _design(near, i, rng)
            information = np.sum((factors @ u) ** 2, axis=1)
            found = _first_step(information, reach, 1.0 / tau2[i] - float(u @ (prior * u)))
            worst = None if found is None or worst is None else max(worst, found)
            if worst is None:
                break
        constant_steps[name] = worst
    per_constant = list(constant_steps.values())
    steps = (None if any(s is None for s in per_constant)
             else max([sample_steps, *(s for s in per_constant if s is not None)]))
    return StepBound(linkage.structure, steps, sample_steps, constant_steps, len(q))


def episode_bound(env: LinkageEnv) -> StepBound:
    """The bound of the episode ``env`` (reset, unwrapped) holds: its object, its start, its
    encoders and its identifier's model-error floor (the hidden truth is read)."""
    if env.linkage is None or env.world is None:
        raise RuntimeError("reset the environment before bounding its episode")
    return step_bound(env.robot, env.linkage, env.world.joint_positions(), env.noise.position,
                      env.identifier.model_error)
