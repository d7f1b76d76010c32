"""The Gymnasium environment: explore an unknown linkage held by two arms."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from ..identification.chain import DEFAULT_CANDIDATES, chain_model, parse_structure
from ..identification.kinematics import DualArmRobot
from .belief import ERROR_CAP, Backend, Belief, estimate_error
from .linkage import PRESETS, Linkage, random_linkage
from .robot import ArmPhysics, default_robot, with_actuation
from .sensors import Disturbance, SensorNoise
from .spaces import ObservationBuilder, action_space, observation_space, parse_action
from .start import StartConfigurationError, solve_start
from .world import World, WorldConfig

RANDOM_ATTEMPTS = 20
"""Random linkages drawn per reset before giving up on finding one both arms can hold."""


class LinkageEnv(gym.Env):
    """
    ## Description

    Two planar 2-link arms rigidly grasp the two ends of an unknown serial linkage -- scissors,
    reading glasses, a telescoping rod, a rigid bar -- forming a closed chain (Kumar, Yun and
    Bajcsy, "Exploration of Unknown Mechanical Assemblies Through Manipulation", 1989).  The
    agent sees only the arms' own joint sensors.  It must move the chain so that the
    identification back end learns how many joints the object has (its mobility), what kind
    they are (revolute R or sliding P) and the object's constant kinematic parameters, without
    breaking anything.  Top-down plane, no gravity, SI units; pymunk physics.

    The mobility of the closed chain is m = 2r + p - 3 = p + 1 (r = 2 joints per arm, p hidden
    joints).  Each step the agent chooses the *primary actuator set* (PAS, section 3.2 of the
    paper): PAS joints are position-controlled along the commanded move (PD servo, torque
    limited), the others (SAS) exert zero torque.  Fewer PAS joints than m leave the chain
    loose: small random disturbances make it drift.  More than m over-constrain it: the servos
    fight the closure and efforts and interaction forces rise sharply.

    ## Action Space

    `Dict({"pas": MultiBinary(4), "move": Box(-1, 1, (4,), float32)})`.  Joint order: arm 1 q1,
    arm 1 q2, arm 2 q1, arm 2 q2.  `pas[k] = 1` makes joint k primary; `move[k]` is its
    commanded velocity as a fraction of `ArmPhysics.max_speed` (rad/s); moves of secondary
    joints are ignored.  Moves are clipped to [-1, 1]; NaN or inf raises `ValueError`.

    ## Observation Space

    A `Dict` (float32 unless noted), always inside its bounds and never NaN:

    | key             | shape | meaning                                                        |
    |-----------------|-------|----------------------------------------------------------------|
    | joint_pos       | (4,)  | measured joint angles (rad, wrapped to [-pi, pi]); q2 relative |
    | joint_vel       | (4,)  | measured joint rates (rad/s, clipped to +-10)                  |
    | joint_effort    | (4,)  | measured joint torques (N m), mean over the step               |
    | pas             | (4,)  | the partition in force (int8 MultiBinary)                      |
    | structure_probs | (n,)  | back end's posterior over `candidates` (rigid, R, P, RR, ...)  |
    | estimate        | (7,)  | best structure's constants a0 a1 a2 theta0..theta3 (m, rad; 0  |
    |                 |       | where that structure has none)                                 |
    | std             | (7,)  | their standard deviations (10 = not identifiable yet)          |
    | residual        | (1,)  | RMS residual of the best fit (m)                               |

    The truth is never observed.  The public robot model is `env.unwrapped.robot` (bases,
    link lengths, forward kinematics); the hidden truth is `env.unwrapped.linkage` (agents may
    read `robot`, never `linkage`).

    ## Rewards

    With e the back end's estimate error in metres (the largest parameter error of the best
    structure against the truth, angles times 0.25 m/rad; `ERROR_CAP` = 0.25 m when the
    structure is wrong or there is no estimate), load = max(F / damage_force,
    T / damage_torque) for the interaction force F (N) and torque T (N m) carried by the
    object's joints and grasps:

        reward = accuracy + force + time + damage
        accuracy = accuracy_weight * (e_before - e_after) / ERROR_CAP
        force    = -force_weight * load**2
        time     = -time_cost
        damage   = -damage_penalty if load > 1 else 0

    The four terms are in `info["reward_terms"]` and sum to the reward.  `accuracy` telescopes:
    over an episode it sums to accuracy_weight times the fraction of the initial error removed.

    ## Starting State

    The object's joints start near their nominal values (within 15 % of their range, uniform);
    the arms' joints solve the closure by inverse kinematics with both elbows away from their
    singular postures.  `Linkage-v0` draws a new random linkage at each reset.

    ## Episode End

    1. Termination: damage (load > 1); the damage penalty is paid.
    2. Truncation: physics failure -- a non-finite state, or constraint drift above
       `drift_tolerance` (m) or `angle_tolerance` (rad); `info["physics_failure"]` says which.
    3. Truncation: `max_episode_steps` (500 steps of 0.04 s by default, set at registration).

    ## Arguments

    - `linkage`: `"scissors"` (Example 1), `"glasses"` (Example 2), `"random"`, or a `Linkage`.
    - `structures`: structures the random generator draws from (default rigid, R, P, RR, RP, PR;
      add `"PP"` on request).
    - `candidates`: structures the back end selects among (default: `structures`).
    - `estimator_every`: back end refit cadence in steps (default 250 = 10 s; 0 disables it);
      `max_samples`: the fit sees at most this many samples, evenly thinned (default 40).
    - `noise`: a `SensorNoise`; `disturbance`: a `Disturbance`.
    - `damage_force` (N), `damage_torque` (N m): safety thresholds.
    - `vision_noise`: `None` (blind, default) or (m, rad) std of a coarse initial guess of the
      constants ("exploration with vision"), which seeds the belief.
    - `world`: a `WorldConfig` (time step, substeps, solver iterations, error_bias, damping).
    - `physics`: an `ArmPhysics` (servo gains, torque limit, max joint speed).
    - reward weights `accuracy_weight`, `force_weight`, `time_cost`, `damage_penalty`.
    - `render_mode`: `None`, `"rgb_array"` or `"human"` (needs the `render` extra: pygame).

    ## Version History

    - v0: initial version.  Before the first release its physics changed once: sliding joints
      became a pin on the slide's normal plus a travel limit (the groove joint drifted by mm),
      pushes act as forces, 30 solver iterations, 0.1 m least radius of gyration.  Scores
      recorded before that change are marked as such in the README.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(
        self,
        linkage: str | Linkage = "scissors",
        *,
        structures: tuple[str, ...] = DEFAULT_CANDIDATES,
        candidates: tuple[str, ...] | None = None,
        estimator_every: int = 250,
        max_samples: int = 40,
        noise: SensorNoise | None = None,
        disturbance: Disturbance | None = None,
        damage_force: float = 150.0,
        damage_torque: float = 30.0,
        vision_noise: tuple[float, float] | None = None,
        world: WorldConfig | None = None,
        physics: ArmPhysics | None = None,
        robot: DualArmRobot | None = None,
        accuracy_weight: float = 10.0,
        force_weight: float = 0.1,
        time_cost: float = 0.01,
        damage_penalty: float = 10.0,
        drift_tolerance: float = 0.01,
        angle_tolerance: float = 0.05,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(linkage, str) and linkage not in PRESETS and linkage != "random":
            raise ValueError(f"linkage must be one of {sorted(PRESETS)}, 'random' or a Linkage")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}")
        self.linkage_spec = linkage
        self.structures = tuple(parse_structure(s) for s in structures)
        fixed = linkage if isinstance(linkage, Linkage) else None
        if candidates is None:
            candidates = self.structures
            for extra in (fixed.structure if fixed else None,
                          None if isinstance(linkage, Linkage) or linkage == "random"
                          else PRESETS[linkage]().structure):
                if extra is not None and extra not in candidates:
                    candidates = (*candidates, extra)
        self.candidates = tuple(parse_structure(s) for s in candidates)
        self.noise = noise or SensorNoise()
        self.disturbance = disturbance or Disturbance()
        world = world or WorldConfig()
        physics = physics or ArmPhysics()
        self.damage_force, self.damage_torque = float(damage_force), float(damage_torque)
        self.vision_noise = vision_noise
        self.world_config, self.physics = world, physics
        self.robot = with_actuation(robot or default_robot(), physics, world.control_period)
        self.weights = dict(accuracy=accuracy_weight, force=force_weight, time=time_cost,
                            damage=damage_penalty)
        self.drift_tolerance, self.angle_tolerance = drift_tolerance, angle_tolerance
        self.backend = Backend(self.candidates, every=estimator_every, max_samples=max_samples,
                               noise=pose_noise(self.robot, self.noise.position))
        self.render_mode = render_mode
        self.action_space = action_space()
        self.observation_space = observation_space(len(self.candidates),
                                                   2.0 * physics.torque_limit)
        self._build_obs = ObservationBuilder(self.observation_space, self.candidates)
        self._relative_pose = _fast_relative_pose(self.robot)
        self.linkage: Linkage | None = None
        self.world: World | None = None
        self._renderer = None

    # -- episode ------------------------------------------------------------------------------

    def _draw_linkage(self) -> tuple[Linkage, np.ndarray, np.ndarray]:
        rng = self.np_random
        spec = self.linkage_spec
        for _ in range(RANDOM_ATTEMPTS):
            if isinstance(spec, Linkage):
                linkage = spec
            elif spec == "random":
                linkage = random_linkage(rng, self.structures)
            else:
                linkage = PRESETS[spec]()
            try:
                arm_q, obj_q = solve_start(self.robot, linkage, rng)
            except StartConfigurationError:
                if spec != "random":
                    raise
                continue
            return linkage, arm_q, obj_q
        raise StartConfigurationError("no random linkage could be held by both arms")

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.linkage, arm_q, obj_q = self._draw_linkage()
        self.world = World(self.robot, self.physics, self.linkage, arm_q, obj_q,
                           self.world_config)
        self.backend.reset(self._vision_prior())
        self._error = self._current_error()
        self._pas = np.zeros(4, dtype=bool)
        self._last_obs = None
        self._peak = (0.0, 0.0)
        self._drift = self.world.closure_drift()
        obs = self._observe(np.zeros(4))
        if self.render_mode == "human":
            self.render()
        return obs, self._info({}, refitted=False, failure="", damaged=False)

    def _vision_prior(self) -> Belief | None:
        if self.vision_noise is None:
            return None
        model = chain_model(self.linkage.structure)
        std = np.where(model.angle_params, self.vision_noise[1], self.vision_noise[0])
        guess = self.linkage.x + self.np_random.normal(0.0, 1.0, model.n_params) * std
        guess, _ = model.canonical(guess)
        uniform = 1.0 / len(self.candidates)
        return Belief({s: uniform for s in self.candidates}, self.linkage.structure,
                      dict(zip(model.param_names, map(float, guess), strict=True)),
                      dict(zip(model.param_names, map(float, std), strict=True)))

    def _current_error(self) -> float:
        b = self.backend.belief
        if b.structure is None:
            return ERROR_CAP
        return estimate_error(self.linkage, b.structure, self.backend.estimate_array())

    def step(self, action):
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        pas, move = parse_action(action)
        world = self.world
        period = world.config.control_period
        world.kick(self.disturbance.draw(self.np_random, len(world.object_bodies), period))
        effort = world.step(pas, move * self.physics.max_speed)
        self._pas = pas
        failure = ""
        self._drift = (np.inf, np.inf)
        if not world.is_finite():
            failure = "non-finite state"
        else:
            drift, angle = self._drift = world.closure_drift()
            if drift > self.drift_tolerance:
                failure = f"closure drift {drift * 1e3:.2f} mm"
            elif angle > self.angle_tolerance:
                failure = f"closure angle drift {angle:.3g} rad"
        if failure:
            obs = self._last_obs
            terms = {"accuracy": 0.0, "force": 0.0, "time": -self.weights["time"], "damage": 0.0}
            info = self._info(terms, refitted=False, failure=failure, damaged=False)
            return obs, sum(terms.values()), False, True, info
        force, torque = world.interaction()
        self._peak = (force, torque)
        load = max(force / self.damage_force, torque / self.damage_torque)
        damaged = load > 1.0
        obs = self._observe(effort)
        z = self._relative_pose(self._measured_pos)
        refitted = self.backend.add(z)
        error = self._current_error() if refitted else self._error
        terms = {
            "accuracy": self.weights["accuracy"] * (self._error - error) / ERROR_CAP,
            "force": -self.weights["force"] * min(load, 10.0) ** 2,
            "time": -self.weights["time"],
            "damage": -self.weights["damage"] if damaged else 0.0,
        }
        self._error = error
        if refitted:
            obs = self._observe(effort, remeasure=False)
        if self.render_mode == "human":
            self.render()
        info = self._info(terms, refitted=refitted, failure="", damaged=damaged)
        return obs, float(sum(terms.values())), damaged, False, info

    def _observe(self, effort: np.ndarray, remeasure: bool = True) -> dict[str, np.ndarray]:
        world = self.world
        if remeasure:
            self._measured_pos, vel, eff = self.noise.measure(
                self.np_random, world.joint_positions(), world.joint_velocities(), effort)
            self._measured = (vel, eff)
        vel, eff = self._measured
        obs = self._build_obs(self._measured_pos, vel, eff, self._pas, self.backend.belief)
        self._last_obs = obs
        return obs

    def _info(self, terms: dict, *, refitted: bool, failure: str, damaged: bool) -> dict:
        drift, angle = self._drift
        b = self.backend.belief
        return {
            "reward_terms": dict(terms),
            "interaction_force": float(self._peak[0]),
            "interaction_torque": float(self._peak[1]),
            "closure_drift": float(drift),
            "angle_drift": float(angle),
            "damaged": bool(damaged),
            "physics_failure": failure,
            "estimate_error": float(self._error),
            "belief_structure": b.structure,
            "refitted": bool(refitted),
            "n_samples": len(self.backend.samples),
        }

    # -- rendering ----------------------------------------------------------------------------

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make()")
            return None
        if self._renderer is None:
            from .rendering import Renderer

            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class _fast_relative_pose:  # noqa: N801  (used like a function)
    """z = T1^-1 T2 for 2-link arms in plain floats (the numpy model costs ~0.1 ms a call)."""

    def __init__(self, robot: DualArmRobot) -> None:
        self.bases = [tuple(map(float, b)) for b in robot.bases]
        self.lengths = [tuple(map(float, ls)) for ls in robot.link_lengths]

    def __call__(self, q) -> np.ndarray:
        (x1, y1, h1), (x2, y2, h2) = self.bases
        (l11, l12), (l21, l22) = self.lengths
        cos, sin = math.cos, math.sin
        a1, b1, a2, b2 = (float(v) for v in q)
        t1, t2 = h1 + a1, h2 + a2
        phi1, phi2 = t1 + b1, t2 + b2
        p1x = x1 + l11 * cos(t1) + l12 * cos(phi1)
        p1y = y1 + l11 * sin(t1) + l12 * sin(phi1)
        p2x = x2 + l21 * cos(t2) + l22 * cos(phi2)
        p2y = y2 + l21 * sin(t2) + l22 * sin(phi2)
        dx, dy = p2x - p1x, p2y - p1y
        c, s = cos(phi1), sin(phi1)
        dphi = (phi2 - phi1 + math.pi) % (2 * math.pi) - math.pi
        return np.array([c * dx + s * dy, -s * dx + c * dy, dphi])


def pose_noise(robot: DualArmRobot, joint_std: float) -> tuple[float, float]:
    """Approximate std (m, rad) of z = T1^-1 T2 from independent joint-encoder noise (rad).

    Each joint error moves the relative pose by at most its lever arm (the arm's reach for
    the shoulder, the last link for the elbow); the angle is a sum of the four joint angles.
    """
    lengths = robot.link_lengths
    levers2 = float(np.sum(np.sum(lengths, axis=1) ** 2 + lengths[:, -1] ** 2))
    floor = 1e-7
    return (max(floor, joint_std * math.sqrt(levers2 / 2.0)),
            max(floor, joint_std * math.sqrt(float(lengths.size))))
