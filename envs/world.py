"""The pymunk world: two 2-link arms rigidly holding a serial linkage, top-down, SI units.

Bodies have no collision shapes (the arms and the object never collide in the plane model), so a
step is pure constraint solving.  Each arm link is a body hinged to the ground or to the previous
link.  The object's two end links are welded to the arms' last links by merging them into those
bodies (a rigid grasp has no relative motion); its middle links are bodies of their own.  A rigid
object (p = 0) is merged into arm 1 and welded to arm 2 by a pivot plus a gear lock.

Hidden joints: a revolute joint is a pivot with a rotary limit and a viscous damper; a sliding
joint is a pin to a far point on the slide's normal (holding the slider on its line), a slide
joint along the axis (the travel limits), a gear lock that stops relative rotation and a
viscous damper along the axis.

Actuation is ours: :meth:`World.step` runs the substeps, computing each arm joint's PD torque in
Python and applying it as equal and opposite body torques, so the efforts are exact and signed.
Python work per substep is kept to four angle and four rate reads and four torque writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from ..identification.kinematics import DualArmRobot
from ..identification.se2 import FloatArray
from .linkage import Linkage, link_frames
from .robot import ArmPhysics

MIN_GYRATION_RADIUS = 0.1
"""Smallest radius of gyration (m) of a body about its centre of mass.  A short middle link
between two heavy arm links slows the solver's convergence: with 0.05 m a slide pressed against
its limit by three servos stayed 0.2 mm off its line; with 0.1 m, under 0.1 mm."""

FAR_ANCHOR = 1.0
"""Distance (m) behind a slide's base of the anchor of its damper and travel limit."""

LINE_RADIUS = 1.0e4
"""Radius (m) of the arc a sliding joint's pin holds its anchor on: 0.2 um from a straight
line over 0.12 m of travel."""


@dataclass(frozen=True)
class WorldConfig:
    """Numerical and physical settings of the simulation.

    Attributes
    ----------
    dt : physics substep (s).
    substeps : substeps per control step; the control period is ``dt * substeps`` (s).
    iterations : pymunk solver iterations per substep.
    error_bias : fraction of a constraint's positional error left uncorrected after 1 s
        (pymunk's default is about 0.0018; smaller corrects drift harder).
    joint_damping : viscous damping of each hidden revolute joint (N m s / rad).
    slide_damping : viscous damping of each hidden sliding joint (N s / m).
    """

    dt: float = 0.004
    substeps: int = 10
    iterations: int = 30
    error_bias: float = 1e-40
    joint_damping: float = 0.02
    slide_damping: float = 0.2

    @property
    def control_period(self) -> float:
        """Duration (s) of one environment step."""
        return self.dt * self.substeps


def _rod_mass_properties(segments: list[tuple[FloatArray, FloatArray, float]]):
    """Total mass, centre of mass and moment about it of uniform rods (start, end, mass)."""
    total = sum(m for _, _, m in segments)
    com = sum(m * (a + b) / 2 for a, b, m in segments) / total
    moment = 0.0
    for a, b, m in segments:
        length2 = float(np.sum((b - a) ** 2))
        offset2 = float(np.sum(((a + b) / 2 - com) ** 2))
        moment += m * (length2 / 12.0 + offset2)
    # Short links get a floor on their moment so that mass ratios stay solvable.
    return total, com, max(moment, total * MIN_GYRATION_RADIUS**2)


def _to_local(frame: FloatArray, point: FloatArray) -> tuple[float, float]:
    """World point to the coordinates of a frame (x, y, heading)."""
    c, s = math.cos(frame[2]), math.sin(frame[2])
    dx, dy = point[0] - frame[0], point[1] - frame[1]
    return (c * dx + s * dy, -s * dx + c * dy)


class World:
    """The simulated closed chain of both arms and the object.

    Parameters
    ----------
    robot : the arms' kinematics (bases, link lengths).
    physics : arm masses and servo gains.
    linkage : the hidden object.
    arm_q : start joint positions (4,), rad, consistent with ``obj_q`` (see
        :func:`kinexplore.envs.start.solve_start`).
    obj_q : start joint variables of the object (p,).
    config : numerical settings.
    """

    def __init__(
        self,
        robot: DualArmRobot,
        physics: ArmPhysics,
        linkage: Linkage,
        arm_q: FloatArray,
        obj_q: FloatArray,
        config: WorldConfig | None = None,
    ) -> None:
        self.robot = robot
        self.physics = physics
        self.linkage = linkage
        config = config or WorldConfig()
        self.config = config
        self.space = pymunk.Space()
        self.space.iterations = config.iterations
        self.space.gravity = (0.0, 0.0)
        self._headings = (float(robot.bases[0, 2]), float(robot.bases[1, 2]))
        arm_q = np.asarray(arm_q, dtype=float)
        poses = [robot.arms[0].link_poses(arm_q[:2]), robot.arms[1].link_poses(arm_q[2:])]
        grasp0 = poses[0][-1]
        frames = link_frames(linkage, grasp0, obj_q)
        self.frames0 = frames
        p = linkage.p

        # Material of each body, in world coordinates: (start, end, mass).  Bodies 0-3 are the
        # arm links (arm 1 link 1, link 2, arm 2 link 1, link 2), then the object's middle links.
        rods: list[list[tuple[FloatArray, FloatArray, float]]] = []
        headings = []
        for k in range(2):
            starts = [robot.bases[k][:2], poses[k][0, :2]]
            for j in range(2):
                rods.append([(np.array(starts[j]), poses[k][j, :2].copy(), physics.link_mass)])
                headings.append(float(poses[k][j, 2]))
        obj_rods = [(seg[0].copy(), seg[1].copy(), linkage.link_mass) for seg in frames.segments]
        rods[1].append(obj_rods[0])
        for i in range(1, p):
            rods.append([obj_rods[i]])
            headings.append(float(frames.links[i][2]))
        if p >= 1:
            rods[3].append(obj_rods[p])

        # Each body's local frame has its origin at the centre of mass and its x-axis along the
        # link, so that anchors need no centre-of-gravity offset.
        self.bodies: list[pymunk.Body] = []
        self.local_rods: list[list[tuple[tuple[float, float], tuple[float, float]]]] = []
        body_frames = []
        for heading, body_rods in zip(headings, rods, strict=True):
            mass, com, moment = _rod_mass_properties(body_rods)
            frame = np.array([com[0], com[1], heading])
            body = pymunk.Body(mass, moment)
            body.angle = heading
            body.position = (float(com[0]), float(com[1]))
            self.bodies.append(body)
            body_frames.append(frame)
            self.local_rods.append([(_to_local(frame, a), _to_local(frame, b))
                                    for a, b, _ in body_rods])
        arm_frames = body_frames[:4]
        object_body_frames = [body_frames[1]] + body_frames[4:]
        if p >= 1:
            object_body_frames.append(body_frames[3])
        self.space.add(*self.bodies)
        # The object's links as bodies: 0 -> arm 1's last link, p -> arm 2's, middle ones own.
        object_bodies = [self.bodies[1]] + self.bodies[4:] + ([self.bodies[3]] if p >= 1 else [])
        self.object_bodies = object_bodies
        self._object_frames = object_body_frames
        # Which rod of a body is the object's material (for rendering).
        self.object_rods = [self.local_rods[1][1]] + [r[0] for r in self.local_rods[4:]]
        if p >= 1:
            self.object_rods.append(self.local_rods[3][1])

        self.position_constraints: list[pymunk.Constraint] = []  # carry forces (N)
        self.angle_constraints: list[pymunk.Constraint] = []  # carry torques (N m)
        self.object_constraints: list[pymunk.Constraint] = []  # the object's own (interaction)
        self._checks: list[tuple] = []  # drift checks: (kind, body_a, local_a, body_b, local_b)

        static = self.space.static_body
        for k in range(2):
            l1, l2 = self.bodies[2 * k], self.bodies[2 * k + 1]
            base = robot.bases[k]
            self._pivot(static, (float(base[0]), float(base[1])), l1,
                        _to_local(arm_frames[2 * k], base[:2]))
            elbow = poses[k][0, :2]
            self._pivot(l1, _to_local(arm_frames[2 * k], elbow), l2,
                        _to_local(arm_frames[2 * k + 1], elbow))

        self._joint_offsets = []  # relative body angle minus joint variable (revolute)
        for j in range(p):
            a, b = object_bodies[j], object_bodies[j + 1]
            fa, fb = object_body_frames[j], object_body_frames[j + 1]
            lo, hi = linkage.joint_limits[j]
            q0 = float(obj_q[j])
            point = frames.joint_points[j]
            if np.any(frames.slide_axes[j]):  # sliding joint
                axis = frames.slide_axes[j]
                origin = frames.links[j + 1][:2]
                anchor = _to_local(fb, origin)
                base = _to_local(fa, point)
                # Chipmunk's groove joint projects a 2-D impulse onto the groove normal, which
                # stops short of zero normal velocity whenever the effective mass is anisotropic:
                # the anchor then leaves the line by up to mm at speed.  A pin to a point far
                # along the normal is a 1-D constraint with no such projection; it holds the
                # anchor on an arc of radius LINE_RADIUS, within travel**2 / (8 LINE_RADIUS)
                # of the straight line.  A slide joint along the axis sets the travel limits.
                normal = np.array([-axis[1], axis[0]])
                middle = point + 0.5 * (lo + hi) * axis
                far_normal = _to_local(fa, middle + LINE_RADIUS * normal)
                c = pymunk.PinJoint(a, b, far_normal, anchor)
                # drift check: the anchor's distance from the line through base along the
                # unit axis (both local to link j-1)
                self._add(c, self.position_constraints,
                          ("line", a, (base, _to_local(fa, point + axis)), b, anchor))
                far = _to_local(fa, point - FAR_ANCHOR * axis)
                limit = pymunk.SlideJoint(a, b, far, anchor, FAR_ANCHOR + lo, FAR_ANCHOR + hi)
                self._add(limit, self.position_constraints)
                self.object_constraints.append(limit)
                gear = pymunk.GearJoint(a, b, float(fb[2] - fa[2]), 1.0)
                self._add(gear, self.angle_constraints, ("gear", a, None, b, None, gear.phase))
                rest = FAR_ANCHOR + q0
                self._add(pymunk.DampedSpring(a, b, far, anchor, rest, 0.0, config.slide_damping))
                c_a, s_a = math.cos(fa[2]), math.sin(fa[2])
                axis_local = (c_a * axis[0] + s_a * axis[1], -s_a * axis[0] + c_a * axis[1])
                self._joint_offsets.append(("P", anchor, base, axis_local))
            else:
                pa, pb = _to_local(fa, point), _to_local(fb, point)
                c = self._pivot(a, pa, b, pb)
                offset = float(fb[2] - fa[2]) - q0
                limit = pymunk.RotaryLimitJoint(a, b, lo + offset, hi + offset)
                self._add(limit, self.angle_constraints)
                self._add(pymunk.DampedRotarySpring(a, b, 0.0, 0.0, config.joint_damping))
                self._joint_offsets.append(("R", offset))
            self.object_constraints.append(c)
        if p == 0:  # weld the rigid object to arm 2 at grasp frame 1
            a, b = self.bodies[1], self.bodies[3]
            g = frames.grasps[1]
            c = self._pivot(a, _to_local(arm_frames[1], g[:2]), b,
                            _to_local(arm_frames[3], g[:2]))
            gear = pymunk.GearJoint(a, b, float(arm_frames[3][2] - arm_frames[1][2]), 1.0)
            self._add(gear, self.angle_constraints, ("gear", a, None, b, None, gear.phase))
            self.object_constraints.append(c)
            self.object_constraints.append(gear)
        for c in self.space.constraints:
            c.error_bias = config.error_bias

        # Servo state
        self.reference = self.joint_positions()
        self.effort = np.zeros(4)
        self._pending_push: list | None = None
        self.time = 0.0

    # -- construction helpers -----------------------------------------------------------------

    def _add(self, c: pymunk.Constraint, group: list | None = None, check: tuple | None = None):
        self.space.add(c)
        if group is not None:
            group.append(c)
        if check is not None:
            self._checks.append(check)
        return c

    def _pivot(self, a, la, b, lb) -> pymunk.PivotJoint:
        c = pymunk.PivotJoint(a, b, la, lb)
        self._add(c, self.position_constraints, ("pivot", a, la, b, lb))
        return c

    # -- state --------------------------------------------------------------------------------

    def joint_positions(self) -> FloatArray:
        """Arm joint angles (4,): [arm 1 q1, arm 1 q2, arm 2 q1, arm 2 q2] (rad, unwrapped)."""
        b = self.bodies
        h1, h2 = self._headings
        return np.array([b[0].angle - h1, b[1].angle - b[0].angle,
                         b[2].angle - h2, b[3].angle - b[2].angle])

    def joint_velocities(self) -> FloatArray:
        """Arm joint rates (4,) in rad/s."""
        w = [body.angular_velocity for body in self.bodies[:4]]
        return np.array([w[0], w[1] - w[0], w[2], w[3] - w[2]])

    def object_joints(self) -> FloatArray:
        """The hidden joint variables (p,): rad for revolute, m for sliding joints."""
        out = []
        for j, info in enumerate(self._joint_offsets):
            a, b = self.object_bodies[j], self.object_bodies[j + 1]
            if info[0] == "R":
                out.append(b.angle - a.angle - info[1])
            else:
                _, anchor, base_local, (ux, uy) = info
                pb = b.local_to_world(anchor)
                base = a.local_to_world(base_local)
                c, s = math.cos(a.angle), math.sin(a.angle)
                out.append((pb[0] - base[0]) * (c * ux - s * uy)
                           + (pb[1] - base[1]) * (s * ux + c * uy))
        return np.array(out, dtype=float)

    def grasp_frames(self) -> FloatArray:
        """World poses of arm 1's and arm 2's end-effector frames, (2, 3)."""
        return np.array(self.robot.end_effectors(self.joint_positions()))

    def closure_drift(self) -> tuple[float, float]:
        """Largest positional (m) and angular (rad) violation over all constraints."""
        worst_pos, worst_ang = 0.0, 0.0
        for check in self._checks:
            kind, a, la, b, lb = check[:5]
            if kind == "pivot":
                pa, pb = a.local_to_world(la), b.local_to_world(lb)
                worst_pos = max(worst_pos, math.hypot(pa[0] - pb[0], pa[1] - pb[1]))
            elif kind == "line":  # distance from the slide's straight line
                g0, g1 = a.local_to_world(la[0]), a.local_to_world(la[1])
                pb = b.local_to_world(lb)
                worst_pos = max(worst_pos, abs((pb[0] - g0[0]) * (g1[1] - g0[1])
                                               - (pb[1] - g0[1]) * (g1[0] - g0[0])))
            else:  # gear lock
                err = b.angle - a.angle - check[5]
                worst_ang = max(worst_ang, abs(err))
        return worst_pos, worst_ang

    def interaction(self) -> tuple[float, float]:
        """Largest force (N) and torque (N m) carried by the object's joints and grasps.

        From the constraint impulses of the last substep: the hidden joints (pivots, slider pins,
        their rotation locks and limits) and, for a rigid object, the weld to arm 2.
        """
        dt = self.config.dt
        force = max((c.impulse for c in self.object_constraints
                     if not isinstance(c, pymunk.GearJoint)), default=0.0) / dt
        torque = max((c.impulse for c in self.angle_constraints), default=0.0) / dt
        return force, torque

    def is_finite(self) -> bool:
        for body in self.bodies:
            x, y = body.position
            if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(body.angle)
                    and math.isfinite(body.angular_velocity)):
                return False
        return True

    # -- stepping -----------------------------------------------------------------------------

    def kick(self, impulses: FloatArray) -> None:
        """Queue disturbance impulses (n_object_bodies, 3) for the next :meth:`step`: (px, py) N s
        at each object body's centre of mass and an angular impulse (N m s).

        They act as forces during the step's first substep.  Chipmunk moves the bodies before it
        solves the constraints, so a velocity set directly would carry the bodies off their
        joints for one substep and leave a closure error of about 0.1 mm on light links; a force
        is resolved by the constraints first.
        """
        dt = self.config.dt
        self._pending_push = [(body, (float(px) / dt, float(py) / dt), float(ang) / dt)
                              for body, (px, py, ang)
                              in zip(self.object_bodies, impulses, strict=False)]

    def step(self, pas: FloatArray, velocity: FloatArray) -> FloatArray:
        """Advance one control period; return the mean applied joint torques (4,) in N m.

        ``pas`` flags the primary joints (position-controlled), ``velocity`` their commanded rates
        (rad/s).  A primary joint's reference moves at its rate and never leads the joint by more
        than ``physics.max_lag``; a joint just made primary starts from where it is.  Secondary
        joints get zero torque.
        """
        phys, cfg = self.physics, self.config
        dt = cfg.dt
        kp, kd, lim, lag = phys.stiffness, phys.damping, phys.torque_limit, phys.max_lag
        b0, b1, b2, b3 = self.bodies[:4]
        h1, h2 = self._headings
        active = [bool(x) for x in pas]
        vel = [float(v) if a else 0.0 for v, a in zip(velocity, active, strict=True)]
        ref = [float(r) for r in self.reference]
        q = [b0.angle - h1, b1.angle - b0.angle, b2.angle - h2, b3.angle - b2.angle]
        for k in range(4):
            if not active[k]:
                ref[k] = q[k]
        total = [0.0, 0.0, 0.0, 0.0]
        push, self._pending_push = self._pending_push, None
        step = self.space.step
        for _ in range(cfg.substeps):
            a0, a1, a2, a3 = b0.angle, b1.angle, b2.angle, b3.angle
            w0, w1, w2, w3 = (b0.angular_velocity, b1.angular_velocity,
                              b2.angular_velocity, b3.angular_velocity)
            q = (a0 - h1, a1 - a0, a2 - h2, a3 - a2)
            qd = (w0, w1 - w0, w2, w3 - w2)
            tau = [0.0, 0.0, 0.0, 0.0]
            for k in range(4):
                if active[k]:
                    r = ref[k] + vel[k] * dt
                    r = min(q[k] + lag, max(q[k] - lag, r))
                    ref[k] = r
                    t = kp * (r - q[k]) + kd * (vel[k] - qd[k])
                    t = lim if t > lim else (-lim if t < -lim else t)
                    tau[k] = t
                    total[k] += t
            b0.torque = tau[0] - tau[1]
            b1.torque = tau[1]
            b2.torque = tau[2] - tau[3]
            b3.torque = tau[3]
            if push:  # after the servo torques, which would overwrite an arm link's torque
                for body, force, torque in push:
                    body.force = force
                    body.torque += torque
                push = None
            step(dt)
        self.time += cfg.control_period
        self.reference = np.array(ref)
        self.effort = np.array(total) / cfg.substeps
        return self.effort

    def world_rods(self) -> list[list[FloatArray]]:
        """World segments (2, 2) of every body's material, for rendering."""
        out = []
        for body, rods in zip(self.bodies, self.local_rods, strict=True):
            out.append([np.array([body.local_to_world(a), body.local_to_world(b)])
                        for a, b in rods])
        return out
