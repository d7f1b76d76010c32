"""What the scene shows, in world coordinates (m; plain numpy, testable without pygame): the
true object at the current configuration and the estimate's ghost."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, TypedDict

import numpy as np

from ..identification.chain import chain_model
from ..identification.se2 import FloatArray
from .frame import Drawable, linkage_of, world_of

if TYPE_CHECKING:
    from ..identification.kinematics import DualArmRobot


class PivotMark(NamedTuple):
    """A hidden revolute joint of the true object (world, m)."""

    point: FloatArray


class SlideMark(NamedTuple):
    """A hidden sliding joint of the true object (world, m): the point on its axis where the
    link before it ends, its rail's two stops, the slider's carriage and the unit axis."""

    point: FloatArray
    rail: tuple[FloatArray, FloatArray]
    carriage: FloatArray
    axis: FloatArray


class TruthGeometry(TypedDict):
    """The true object at one configuration (world, m); see :func:`truth_geometry`."""

    material: list[FloatArray]
    joints: list[PivotMark | SlideMark]
    grasps: FloatArray
    object_points: FloatArray
    segments: list[FloatArray]
    points: FloatArray


class GhostGeometry(TypedDict):
    """An estimate's chain hung from arm 1's grasp (world, m); see :func:`ghost_geometry`."""

    skeleton: FloatArray
    joints: list[tuple[str, FloatArray]]
    end: FloatArray


def truth_geometry(env: Drawable) -> TruthGeometry:
    """The true object at the current configuration (world, m): its material (the physics'
    rods), joints (pivots, and slides with their rail ends, carriage and axis), grasp frames,
    and the points the views must hold."""
    from .linkage import link_frames

    world, linkage = world_of(env), linkage_of(env)
    q = world.object_joints()
    frames = link_frames(linkage, world.grasp_frames()[0], q)
    rods = world.world_rods()
    material = [r[0] for r in rods[4:]]  # every object link is a body of its own
    joints: list[PivotMark | SlideMark] = []
    obj = [frames.grasps[:, :2], *material]
    for j in range(linkage.p):
        point = frames.joint_points[j]
        axis = frames.slide_axes[j]
        if np.any(axis):
            lo, hi = linkage.joint_limits[j]
            rail = (point + lo * axis, point + hi * axis)
            joints.append(SlideMark(point, rail, point + q[j] * axis, axis))
            obj.append(np.array([point, *rail]))
        else:
            joints.append(PivotMark(point))
            obj.append(point[None, :])
    segments = [seg for body in rods for seg in body]
    obj_points = np.vstack(obj)
    return {"material": material, "joints": joints, "grasps": frames.grasps,
            "object_points": obj_points, "segments": segments,
            "points": np.vstack([obj_points, *segments])}



def ghost_geometry(structure: str, estimate: dict[str, float], robot: DualArmRobot,
                   arm_q: FloatArray) -> GhostGeometry | None:
    """The chain of an estimate hung from arm 1's grasp, its joints fitted to the pose.

    Returns the skeleton (the polyline grasp 1, joint points, slider points, chain end), the
    joints (kind, world point) and the chain's end (where grasp 2 would be), or None if the
    joints cannot be fitted.  The skeleton draws every chain in the same way whatever its joint
    limits: a sliding joint is the segment from its axis' foot to the slider, so a P chain's
    ghost is as long as its slide's current extension.
    """
    from ..identification import fit_joints
    from .linkage import Linkage, link_frames

    model = chain_model(structure)
    x = np.array([estimate[n] for n in model.param_names], dtype=float)
    z = robot.relative_pose(arm_q)
    try:
        q = fit_joints(structure, x, z[None, :])[0] if model.p else np.zeros(0)
        if not np.all(np.isfinite(q)):
            return None
        # limits only have to contain q; the skeleton does not use them
        ghost = Linkage(structure, dict(zip(model.param_names, x, strict=True)),
                        tuple((v - 1.0, v + 1.0) for v in q), tuple(q))
        frames = link_frames(ghost, robot.end_effectors(arm_q)[0], q)
    except (ValueError, np.linalg.LinAlgError):
        return None
    skeleton = [frames.grasps[0][:2]]
    joints = []
    for j in range(model.p):
        kind = "P" if np.any(frames.slide_axes[j]) else "R"
        joints.append((kind, frames.joint_points[j]))
        skeleton.append(frames.joint_points[j])
        if kind == "P":
            skeleton.append(frames.links[j + 1][:2])
    skeleton.append(frames.grasps[1][:2])
    return {"skeleton": np.array(skeleton), "joints": joints, "end": frames.grasps[1][:2]}


def ghost_of(env: Drawable) -> GhostGeometry | None:
    belief = env.identifier.posterior
    if belief.structure is None:
        return None
    return ghost_geometry(belief.structure, belief.estimate, env.robot,
                          world_of(env).joint_positions())
