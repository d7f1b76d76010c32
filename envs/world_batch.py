"""Many worlds stepped together in one pymunk Space, their servos in numpy."""

from __future__ import annotations

import operator

import numpy as np
import pymunk
import pymunk.batch

from ..identification.se2 import FloatArray
from .world import World, slip

_READ = pymunk.batch.BodyFields.ANGLE | pymunk.batch.BodyFields.ANGULAR_VELOCITY
"""What :class:`WorldBatch` reads of every body each substep (packed angle, then rate)."""
_PUSH = pymunk.batch.BodyFields.FORCE | pymunk.batch.BodyFields.TORQUE
"""What it writes in a step's first substep (force x, y, then torque); later ones: torques."""


class WorldBatch:
    """Many worlds stepped together: every chain in one pymunk Space, their servos in numpy.

    The chains share no body and have no collision shapes, so they never interact, and the
    constraint solver (a sweep over the space's constraints, each touching its two bodies only)
    does for each chain exactly what that chain's own space does, provided the chain's
    constraints keep their order: they are added in each world's construction order, and the
    space is rebuilt whole whenever its set of chains changes (Chipmunk removes an object by
    moving the last one into its place, which would reorder the others).  Warm starting scales
    a chain's cached impulses by the ratio of this substep to the space's last one; a fresh
    chain's are zero either way, so it starts as it would in its own space.

    :meth:`step` applies :meth:`World.step`'s servo and bookkeeping to all chains at once, with
    one read of every body's angle and rate and one write of the torques per substep; a chain
    damaged at a substep leaves the space at once (its bodies keep the state of that substep)
    while the others go on.  Each world's ``effort``, ``peak``, ``reference``,
    ``damaged_substep`` and ``time`` end as :meth:`World.step` would leave them.  A world once
    stepped here is stepped here only (its own ``World.step`` refuses).
    """

    def __init__(self) -> None:
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self._members: list[World] = []
        self._read = pymunk.batch.Buffer()
        self._torques = np.zeros(0)  # every body's torque, in the space's order
        self._write = pymunk.batch.Buffer()
        self._hold([])

    def _hold(self, worlds: list[World]) -> None:
        """Make the space hold exactly ``worlds``' chains, in this order, and index them."""
        space = self.space
        if self._members and len(worlds) == len(self._members) and all(
                a is b for a, b in zip(worlds, self._members, strict=True)):
            return
        for world in self._members:
            space.remove(*world.constraints, *world.bodies)
        for world in worlds:
            if world.bodies[0].space is not None:  # still in its own space
                world.space.remove(*world.constraints, *world.bodies)
            space.add(*world.bodies, *world.constraints)
        self._members = list(worlds)
        ids = pymunk.batch.Buffer()
        pymunk.batch.get_space_bodies(space, pymunk.batch.BodyFields.BODY_ID, ids)
        row_of = {body_id: row for row, body_id
                  in enumerate(memoryview(ids.int_buf()).cast("P"))}
        m, n_rows = len(worlds), len(row_of)
        arms = np.array([[row_of[b.id] for b in w.bodies[:4]] for w in worlds],
                        dtype=np.intp).reshape(m, 4)
        self._arm_rows = arms.reshape(-1)
        self._object_rows = [[row_of[b.id] for b in w.object_bodies] for w in worlds]
        # The joint angles and rates are differences over the read records extended by each
        # member's two base headings and a zero: q = ext[a] - ext[b], qd = ext[ad] - ext[bd].
        heading = 2 * n_rows + 2 * np.arange(m)
        zero = np.full(m, 2 * n_rows + 2 * m)
        self._extra = np.append(np.array([w._headings for w in worlds], dtype=float), 0.0)
        self._a = (2 * arms).reshape(-1)
        self._b = np.stack([heading, 2 * arms[:, 0], heading + 1, 2 * arms[:, 2]],
                           axis=1).reshape(-1)
        self._ad = self._a + 1
        self._bd = np.stack([zero, 2 * arms[:, 0] + 1, zero, 2 * arms[:, 2] + 1],
                            axis=1).reshape(-1)
        self._torques = np.zeros(n_rows)
        self._write = pymunk.batch.Buffer()
        self._write.set_float_buf(self._torques)

    def _joints(self) -> tuple[FloatArray, FloatArray]:
        """The members' arm joint angles and rates, (4 members,) each, as World.step has them."""
        self._read.clear()
        pymunk.batch.get_space_bodies(self.space, _READ, self._read)
        records = np.frombuffer(self._read.float_buf(), dtype=np.float64)
        if len(records) != 2 * len(self._torques):  # a body the index does not know of
            raise RuntimeError("the batch's space holds bodies of no member world")
        ext = np.concatenate((records, self._extra))
        return ext[self._a] - ext[self._b], ext[self._ad] - ext[self._bd]

    def _apply(self, tau: FloatArray, pushes: list[list | None] | None) -> None:
        """The members' joint torques (4 members,) as body torques (each joint's torque on its
        link, its reaction on the link before); ``pushes``: the members' queued kicks."""
        links = tau.copy()
        links[0::4] -= tau[1::4]
        links[2::4] -= tau[3::4]
        if pushes is None or not any(pushes):
            self._torques[self._arm_rows] = links
            pymunk.batch.set_space_bodies(self.space, pymunk.batch.BodyFields.TORQUE,
                                          self._write)
            return
        out = np.zeros((len(self._torques), 3))  # force x, y and torque, as World.step sets
        out[self._arm_rows, 2] = links
        for rows, push in zip(self._object_rows, pushes, strict=True):
            for row, (_, force, torque) in zip(rows, push or (), strict=False):
                out[row, :2] = force
                out[row, 2] += torque
        buffer = pymunk.batch.Buffer()
        buffer.set_float_buf(out.reshape(-1))
        pymunk.batch.set_space_bodies(self.space, _PUSH, buffer)

    def step(self, worlds: list[World], pas: FloatArray, velocity: FloatArray,
             limits: FloatArray) -> FloatArray:
        """Advance every world one control period, as :meth:`World.step` does each with its
        row of ``pas`` (n, 4), ``velocity`` (n, 4, rad/s) and ``limits`` (n, 2: N, N m);
        return the mean applied joint torques (n, 4) in N m.  The worlds share one
        :class:`WorldConfig` and one :class:`ArmPhysics`."""
        n = len(worlds)
        if not n:
            return np.zeros((0, 4))
        phys, cfg = worlds[0].physics, worlds[0].config
        if any(w.config != cfg or w.physics != phys for w in worlds):
            raise ValueError("a WorldBatch steps worlds of one WorldConfig and ArmPhysics")
        self.space.iterations = cfg.iterations
        dt = cfg.dt
        kp, kd, lim, lag = phys.stiffness, phys.damping, phys.torque_limit, phys.max_lag
        self._hold(worlds)
        # State of the chains still in the space, flat over their joints (4 per chain).
        live = list(range(n))
        moving = np.asarray(pas, dtype=bool).reshape(-1)
        v = np.where(moving, np.asarray(velocity, dtype=float).reshape(-1), 0.0)
        vdt = v * dt
        ref = np.concatenate([np.asarray(w.reference, dtype=float) for w in worlds])
        total = np.zeros(4 * n)
        impulse_limits = (np.asarray(limits, dtype=float).reshape(n, 2) * dt).tolist()
        measured = [(w._force_impulses, w._torque_impulses) for w in worlds]
        peaks = [[0.0, 0.0] for _ in range(n)]  # largest impulses (N s, N m s)
        done = [0] * n
        result_ref, result_total = np.zeros((n, 4)), np.zeros((n, 4))
        pushes: list[list | None] | None = [w._pending_push for w in worlds]
        for w in worlds:
            w._pending_push = None
            w.damaged_substep = None
        impulse = operator.attrgetter("impulse")
        frictional = [i for i in live if worlds[i].clutches]
        for substep in range(cfg.substeps):
            q, qd = self._joints()
            if substep == 0:  # a joint just made primary starts from where it is
                ref = np.where(moving, ref, q)
            ref = np.where(moving, np.minimum(q + lag, np.maximum(q - lag, ref + vdt)), ref)
            t = kp * (ref - q) + kd * (v - qd)
            tau = np.where(moving, np.minimum(lim, np.maximum(-lim, t)), 0.0)
            total += tau
            self._apply(tau, pushes)
            pushes = None
            self.space.step(dt)
            for i in frictional:
                slip(worlds[i].clutches, dt)
            broken = []
            for k, i in enumerate(live):
                forces, torques = measured[i]
                f, tq = max(map(impulse, forces)), max(map(impulse, torques))
                done[i] += 1
                peak = peaks[i]
                if f > peak[0]:
                    peak[0] = f
                if tq > peak[1]:
                    peak[1] = tq
                if f > impulse_limits[i][0] or tq > impulse_limits[i][1]:
                    worlds[i].damaged_substep = substep
                    broken.append(k)
            if broken:  # those chains stop here; the others go on without them
                keep = np.ones(len(live), dtype=bool)
                keep[broken] = False
                for k in broken:
                    result_ref[live[k]] = ref[4 * k:4 * k + 4]
                    result_total[live[k]] = total[4 * k:4 * k + 4]
                joints = np.repeat(keep, 4)
                moving, v, vdt = moving[joints], v[joints], vdt[joints]
                ref, total = ref[joints], total[joints]
                live = [i for k, i in enumerate(live) if keep[k]]
                frictional = [i for i in live if worlds[i].clutches]
                self._hold([worlds[i] for i in live])
                if not live:
                    break
        result_ref[live] = ref.reshape(-1, 4)
        result_total[live] = total.reshape(-1, 4)
        effort = result_total / np.array(done, dtype=float)[:, None]
        for i, w in enumerate(worlds):
            w.time += dt * done[i]
            w.peak = (peaks[i][0] / dt, peaks[i][1] / dt)
            w.reference = result_ref[i].copy()
            w.effort = effort[i].copy()
        return effort
