"""The pymunk world: two 2-link arms rigidly holding a serial linkage, top-down, SI units.

Bodies have no collision shapes (the arms and the object never collide in the plane model), so a
step is pure constraint solving.  Each arm link is a body hinged to the ground or to the previous
link.  Every object link is a body of its own; each grasp is a weld (a pivot plus a gear lock)
between an end link of the object and an arm's last link, so that the wrench a grasp carries is
measured as the constraint's impulse, like that of a hidden joint.  A rigid object (p = 0) is one
body welded to both arms.

Hidden joints: a revolute joint is a pivot with a rotary limit and a viscous damper; a sliding
joint is a pin to a far point on the slide's normal (holding the slider on its line), a slide
joint along the axis (the travel limits), a gear lock that stops relative rotation and a
viscous damper along the axis.  A joint with dry friction (:mod:`.dynamics`) also has a
*clutch*: a constraint that holds the joint's relative rate at zero with a capped force (a
zero-rate simple motor for a revolute joint, in N m; for a sliding joint a pin along the axis
with no positional correction, so it acts on the rate alone, in N).  The cap is the joint's
stiction while it sticks and its sliding friction once it slips (see :func:`slip`).

Actuation is ours: :meth:`World.step` runs the substeps, computing each arm joint's PD torque in
Python and applying it as equal and opposite body torques, so the efforts are exact and signed.
Python work per substep is kept to four angle and four rate reads, four torque writes and the
impulse reads of the measured constraints (the load is judged on every substep).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from operator import attrgetter

import numpy as np
import pymunk

from ..identification.kinematics import DualArmRobot
from ..identification.se2 import FloatArray
from .bodies import (
    FAR_ANCHOR,
    LINE_RADIUS,
    Check,
    RevoluteInfo,
    SlideInfo,
    rod_mass_properties,
    to_local,
)
from .linkage import Linkage, link_frames
from .robot import ArmPhysics

IMPULSE = attrgetter("impulse")
"""A constraint's impulse over the substep just solved (N s, or N m s for a rotary one)."""


@dataclass(frozen=True)
class WorldConfig:
    """Numerical and physical settings of the simulation.

    Attributes
    ----------
    dt : physics substep (s).
    substeps : substeps per control step; the control period is ``dt * substeps`` (s).
    iterations : pymunk solver iterations per substep (50: with the grasps as welds of light
        end links, 30 left a slide pressed by three servos 0.17 mm off its line, 50 keeps every
        slide of tests/test_env_physics.py within 0.1 mm at no measurable cost).
    error_bias : fraction of a constraint's positional error left uncorrected after 1 s
        (pymunk's default is about 0.0018; smaller corrects drift harder).
    joint_damping : viscous damping of each hidden revolute joint (N m s / rad).
    slide_damping : viscous damping of each hidden sliding joint (N s / m).
    """

    dt: float = 0.004
    substeps: int = 10
    iterations: int = 50
    error_bias: float = 1e-40
    joint_damping: float = 0.02
    slide_damping: float = 0.2

    @property
    def control_period(self) -> float:
        """Duration (s) of one environment step."""
        return self.dt * self.substeps



SATURATED = 1.0 - 1e-9
"""A clutch whose impulse reaches this fraction of its cap is slipping (the solver clamps a
capped constraint's accumulated impulse at exactly its cap times the substep)."""


def slip(clutches: Sequence[tuple[pymunk.Constraint, float, float]], dt: float) -> None:
    """After a substep of ``dt`` (s): each friction clutch (constraint, sliding friction,
    stiction) whose impulse reached its cap slips, so its next cap is the sliding friction;
    one that held (its impulse below the cap: the joint was brought to rest) sticks, and its
    next cap is the stiction.  Stick-slip: a joint at rest needs its stiction to break loose,
    then slides against the lower friction until the load across it falls short of stopping
    it."""
    for c, sliding, stiction in clutches:
        c.max_force = sliding if c.impulse >= c.max_force * dt * SATURATED else stiction


class World:
    """The simulated closed chain of both arms and the object.

    Every object link is a body of its own; the grasps are welds (a pivot plus a rotation lock)
    between the object's end links and the arms' last links, so the wrench each grasp carries
    is measured like that of any hidden joint.

    Parameters
    ----------
    robot : the arms' kinematics (bases, link lengths).
    physics : arm masses and servo gains.
    linkage : the hidden object.
    arm_q : start joint positions (4,), rad, consistent with ``obj_q`` (see
        :func:`kinexplore.envs.start.solve_start`).
    obj_q : start joint variables of the object (p,).
    config : numerical settings.
    friction : each hidden joint's (sliding friction, stiction) (N m revolute, N sliding), or
        None for frictionless joints (a joint with zero stiction gets no clutch).
    """

    def __init__(
        self,
        robot: DualArmRobot,
        physics: ArmPhysics,
        linkage: Linkage,
        arm_q: FloatArray,
        obj_q: FloatArray,
        config: WorldConfig | None = None,
        friction: Sequence[tuple[float, float]] | None = None,
    ) -> None:
        self.robot = robot
        self.physics = physics
        self.linkage = linkage
        self.config = config or WorldConfig()
        self.space = pymunk.Space()
        self.space.iterations = self.config.iterations
        self.space.gravity = (0.0, 0.0)
        self._headings = (float(robot.bases[0, 2]), float(robot.bases[1, 2]))
        arm_q = np.asarray(arm_q, dtype=float)
        self._arm_poses = [robot.arms[0].link_poses(arm_q[:2]),
                           robot.arms[1].link_poses(arm_q[2:])]
        self.frames0 = link_frames(linkage, self._arm_poses[0][-1], obj_q)
        self.force_constraints: list[pymunk.Constraint] = []  # carry forces (N)
        self.torque_constraints: list[pymunk.Constraint] = []  # carry torques (N m)
        self._checks: list[Check] = []
        self._joint_info: list[RevoluteInfo | SlideInfo] = []
        self._clutches: list[tuple[pymunk.Constraint, float, float]] = []
        self._friction = tuple(friction) if friction is not None else ((0.0, 0.0),) * linkage.p
        if len(self._friction) != linkage.p:
            raise ValueError(f"need friction for {linkage.p} joints, got {len(self._friction)}")
        self._build_bodies()
        self._add_arm_joints()
        for j in range(linkage.p):
            if np.any(self.frames0.slide_axes[j]):
                self._add_slide(j, float(obj_q[j]))
            else:
                self._add_revolute(j, float(obj_q[j]))
        self._weld_grasps()
        for c in self.space.constraints:
            c.error_bias = self.config.error_bias
        self.clutches = tuple(self._clutches)
        self._force_impulses = tuple(self.force_constraints)
        self._torque_impulses = tuple(self.torque_constraints)
        self.constraints = tuple(self.space.constraints)  # in the order the solver sweeps them

        # Servo state
        self.reference = self.joint_positions()
        self.effort = np.zeros(4)
        self.peak = (0.0, 0.0)
        self.damaged_substep: int | None = None
        self._pending_push: list | None = None
        self.time = 0.0

    # -- construction -------------------------------------------------------------------------

    def _build_bodies(self) -> None:
        """Bodies 0-3 are the arm links (arm 1 link 1, link 2, arm 2 link 1, link 2), then the
        object's links 0..p.  Each body's frame has its origin at the centre of mass and its
        x-axis along the link, so that anchors need no centre-of-gravity offset."""
        robot, poses, frames = self.robot, self._arm_poses, self.frames0
        rods: list[tuple[FloatArray, FloatArray, float]] = []
        headings: list[float] = []
        for k in range(2):
            starts = [robot.bases[k][:2], poses[k][0, :2]]
            for j in range(2):
                rods.append((np.array(starts[j]), poses[k][j, :2].copy(),
                             self.physics.link_mass))
                headings.append(float(poses[k][j, 2]))
        for i, seg in enumerate(frames.segments):
            rods.append((seg[0].copy(), seg[1].copy(), self.linkage.link_mass))
            headings.append(float(frames.links[i][2]))
        self.bodies: list[pymunk.Body] = []
        self.local_rods: list[list[tuple[tuple[float, float], tuple[float, float]]]] = []
        self.body_frames: list[FloatArray] = []
        for heading, (a, b, m) in zip(headings, rods, strict=True):
            mass, com, moment = rod_mass_properties([(a, b, m)])
            frame = np.array([com[0], com[1], heading])
            body = pymunk.Body(mass, moment)
            body.angle = heading
            body.position = (float(com[0]), float(com[1]))
            self.bodies.append(body)
            self.body_frames.append(frame)
            self.local_rods.append([(to_local(frame, a), to_local(frame, b))])
        self.space.add(*self.bodies)
        self.object_bodies = self.bodies[4:]
        self._object_frames = self.body_frames[4:]
        self.object_rods = [r[0] for r in self.local_rods[4:]]

    def _add_arm_joints(self) -> None:
        static = self.space.static_body
        frames = self.body_frames
        for k in range(2):
            l1, l2 = self.bodies[2 * k], self.bodies[2 * k + 1]
            base = self.robot.bases[k]
            self._pivot(static, (float(base[0]), float(base[1])), l1,
                        to_local(frames[2 * k], base[:2]), measured=False)
            elbow = self._arm_poses[k][0, :2]
            self._pivot(l1, to_local(frames[2 * k], elbow), l2,
                        to_local(frames[2 * k + 1], elbow), measured=False)

    def _add_revolute(self, j: int, q0: float) -> None:
        """Hidden revolute joint j: a pivot, a rotary limit and a viscous damper."""
        a, b = self.object_bodies[j], self.object_bodies[j + 1]
        fa, fb = self._object_frames[j], self._object_frames[j + 1]
        lo, hi = self.linkage.joint_limits[j]
        point = self.frames0.joint_points[j]
        self._pivot(a, to_local(fa, point), b, to_local(fb, point))
        offset = float(fb[2] - fa[2]) - q0
        self._add(pymunk.RotaryLimitJoint(a, b, lo + offset, hi + offset),
                  self.torque_constraints)
        self._add(pymunk.DampedRotarySpring(a, b, 0.0, 0.0, self.config.joint_damping))
        self._add_clutch(j, pymunk.SimpleMotor(a, b, 0.0))
        self._joint_info.append(RevoluteInfo(offset))

    def _add_slide(self, j: int, q0: float) -> None:
        """Hidden sliding joint j.

        Chipmunk's groove joint projects a 2-D impulse onto the groove normal, which stops short
        of zero normal velocity whenever the effective mass is anisotropic: the anchor then
        leaves the line by up to mm at speed.  A pin to a point far along the normal is a 1-D
        constraint with no such projection; it holds the anchor on an arc of radius
        LINE_RADIUS, within travel**2 / (8 LINE_RADIUS) of the straight line.  A slide joint
        along the axis sets the travel limits, a gear lock stops relative rotation and a damped
        spring of zero stiffness is the viscous damper.
        """
        a, b = self.object_bodies[j], self.object_bodies[j + 1]
        fa, fb = self._object_frames[j], self._object_frames[j + 1]
        lo, hi = self.linkage.joint_limits[j]
        point, axis = self.frames0.joint_points[j], self.frames0.slide_axes[j]
        anchor = to_local(fb, self.frames0.links[j + 1][:2])
        base = to_local(fa, point)
        normal = np.array([-axis[1], axis[0]])
        middle = point + 0.5 * (lo + hi) * axis
        far_normal = to_local(fa, middle + LINE_RADIUS * normal)
        self._add(pymunk.PinJoint(a, b, far_normal, anchor), self.force_constraints,
                  Check("line", a, (base, to_local(fa, point + axis)), b, anchor))
        far = to_local(fa, point - FAR_ANCHOR * axis)
        self._add(pymunk.SlideJoint(a, b, far, anchor, FAR_ANCHOR + lo, FAR_ANCHOR + hi),
                  self.force_constraints)
        self._lock(a, b, float(fb[2] - fa[2]))
        self._add(pymunk.DampedSpring(a, b, far, anchor, FAR_ANCHOR + q0, 0.0,
                                      self.config.slide_damping))
        self._add_clutch(j, pymunk.PinJoint(a, b, far, anchor), positional=False)
        c_a, s_a = math.cos(fa[2]), math.sin(fa[2])
        axis_local = (c_a * axis[0] + s_a * axis[1], -s_a * axis[0] + c_a * axis[1])
        self._joint_info.append(SlideInfo(anchor, base, axis_local))

    def _add_clutch(self, j: int, c: pymunk.Constraint, positional: bool = True) -> None:
        """Joint j's friction clutch ``c`` (a rate constraint, capped), if it has friction."""
        sliding, stiction = self._friction[j]
        if stiction <= 0.0:
            return
        if not 0.0 <= sliding <= stiction:
            raise ValueError(f"joint {j}: need 0 <= friction <= stiction, got "
                             f"({sliding}, {stiction})")
        c.max_force = stiction  # at rest
        if not positional:
            c.max_bias = 0.0  # the pin acts on the rate only: a slipping slide stays where it is
        self._add(c)
        self._clutches.append((c, sliding, stiction))

    def _weld_grasps(self) -> None:
        """Each grasp: the object's end link welded to the arm's last link at the grasp frame."""
        frames = self.frames0.grasps
        ends = ((self.bodies[1], self.body_frames[1], self.object_bodies[0],
                 self._object_frames[0], frames[0]),
                (self.bodies[3], self.body_frames[3], self.object_bodies[-1],
                 self._object_frames[-1], frames[1]))
        for arm, f_arm, link, f_link, grasp in ends:
            self._pivot(arm, to_local(f_arm, grasp[:2]), link, to_local(f_link, grasp[:2]))
            self._lock(arm, link, float(f_link[2] - f_arm[2]))

    def _add(self, c: pymunk.Constraint, group: list | None = None,
             check: Check | None = None) -> pymunk.Constraint:
        self.space.add(c)
        if group is not None:
            group.append(c)
        if check is not None:
            self._checks.append(check)
        return c

    def _pivot(self, a: pymunk.Body, la: tuple[float, float], b: pymunk.Body,
               lb: tuple[float, float], measured: bool = True) -> pymunk.PivotJoint:
        c = pymunk.PivotJoint(a, b, la, lb)
        self._add(c, self.force_constraints if measured else None, Check("pivot", a, la, b, lb))
        return c

    def _lock(self, a: pymunk.Body, b: pymunk.Body, phase: float) -> pymunk.GearJoint:
        gear = pymunk.GearJoint(a, b, phase, 1.0)
        self._add(gear, self.torque_constraints, Check("gear", a, None, b, None, phase))
        return gear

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
        for j, info in enumerate(self._joint_info):
            a, b = self.object_bodies[j], self.object_bodies[j + 1]
            if isinstance(info, RevoluteInfo):
                out.append(b.angle - a.angle - info.offset)
            else:
                ux, uy = info.axis
                pb = b.local_to_world(info.anchor)
                base = a.local_to_world(info.base)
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
        for kind, a, la, b, lb, phase in self._checks:
            if kind == "pivot":
                pa, pb = a.local_to_world(la), b.local_to_world(lb)
                worst_pos = max(worst_pos, math.hypot(pa[0] - pb[0], pa[1] - pb[1]))
            elif kind == "line":  # distance from the slide's straight line
                g0, g1 = a.local_to_world(la[0]), a.local_to_world(la[1])
                pb = b.local_to_world(lb)
                worst_pos = max(worst_pos, abs((pb[0] - g0[0]) * (g1[1] - g0[1])
                                               - (pb[1] - g0[1]) * (g1[0] - g0[0])))
            else:  # gear lock
                err = b.angle - a.angle - phase
                worst_ang = max(worst_ang, abs(err))
        return worst_pos, worst_ang

    def interaction(self) -> tuple[float, float]:
        """Largest force (N) and torque (N m) the object's joints and grasps carried during the
        last :meth:`step`, over every one of its substeps (pivots, slider pins and travel limits,
        rotation locks and rotary limits, both grasp welds)."""
        return self.peak

    def substep_load(self) -> tuple[float, float]:
        """Largest force (N) and torque (N m) over the measured constraints in the substep just
        solved (each constraint's impulse over the substep): the reference the step's
        :attr:`peak` is checked against."""
        dt = self.config.dt
        force = max(map(IMPULSE, self._force_impulses)) / dt
        torque = max(map(IMPULSE, self._torque_impulses)) / dt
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

    def step(self, pas: FloatArray, velocity: FloatArray,
             limits: tuple[float, float] = (math.inf, math.inf)) -> FloatArray:
        """Advance one control period; return the mean applied joint torques (4,) in N m.

        ``pas`` flags the primary joints (position-controlled), ``velocity`` their commanded rates
        (rad/s).  A primary joint's reference moves at its rate and never leads the joint by more
        than ``physics.max_lag``; a joint just made primary starts from where it is.  Secondary
        joints get zero torque.

        The largest force and torque over every substep is kept in :attr:`peak`.  ``limits``
        (force N, torque N m) are the object's damage thresholds: the step stops at the first
        substep whose load crosses one, and :attr:`damaged_substep` says which (else None).
        """
        if self.bodies[0].space is not self.space:
            raise RuntimeError("this world's chain has moved to a WorldBatch; step it there")
        phys, cfg = self.physics, self.config
        dt = cfg.dt
        kp, kd, lim, lag = phys.stiffness, phys.damping, phys.torque_limit, phys.max_lag
        b0, b1, b2, b3 = self.bodies[:4]
        h1, h2 = self._headings
        active = [bool(x) for x in pas]
        vel = [float(v) if a else 0.0 for v, a in zip(velocity, active, strict=True)]
        ref = [float(r) for r in self.reference]
        q = (b0.angle - h1, b1.angle - b0.angle, b2.angle - h2, b3.angle - b2.angle)
        for k in range(4):
            if not active[k]:
                ref[k] = q[k]
        total = [0.0, 0.0, 0.0, 0.0]
        push, self._pending_push = self._pending_push, None
        step = self.space.step
        forces, torques = self._force_impulses, self._torque_impulses
        clutches = self.clutches
        force_limit, torque_limit = limits[0] * dt, limits[1] * dt  # as impulses (N s, N m s)
        peak_f = peak_t = 0.0
        self.damaged_substep = None
        done = 0
        for substep in range(cfg.substeps):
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
            if clutches:
                slip(clutches, dt)
            done += 1
            f = max(map(IMPULSE, forces))
            t = max(map(IMPULSE, torques))
            peak_f = f if f > peak_f else peak_f
            peak_t = t if t > peak_t else peak_t
            if f > force_limit or t > torque_limit:
                self.damaged_substep = substep
                break
        self.time += dt * done
        self.peak = (peak_f / dt, peak_t / dt)
        self.reference = np.array(ref)
        self.effort = np.array(total) / done
        return self.effort

    def world_rods(self) -> list[list[FloatArray]]:
        """World segments (2, 2) of every body's material, for rendering."""
        out = []
        for body, rods in zip(self.bodies, self.local_rods, strict=True):
            out.append([np.array([body.local_to_world(a), body.local_to_world(b)])
                        for a, b in rods])
        return out

