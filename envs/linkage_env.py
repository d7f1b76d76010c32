"""The Gymnasium environment: explore an unknown linkage held by two arms."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from ..identification.chain import DEFAULT_CANDIDATES, parse_structure
from ..identification.kinematics import DualArmRobot
from ..identification.online import OnlineIdentifier, Posterior
from ..identification.scoring import ERROR_CAP, estimate_error, within_tolerance
from .config import coerce
from .dynamics import HiddenDynamics, ObjectDynamics, draw_dynamics, draw_stops
from .linkage import PRESETS, Linkage, LinkageRanges, random_linkage
from .prior import PublicPrior
from .robot import (
    POSE_NOISE_FLOOR,
    ArmPhysics,
    RelativePose,
    SteadyLoad,
    default_robot,
    with_actuation,
)
from .sensors import Disturbance, SensorNoise, vision_reading
from .spaces import ObservationBuilder, action_space, observation_space, parse_action
from .start import StartConfigurationError, solve_start
from .world import World, WorldConfig

if TYPE_CHECKING:  # pygame and the renderer load at the first render()
    from .rendering import Renderer

RANDOM_ATTEMPTS = 20
"""Random linkages drawn per reset before giving up on finding one both arms can hold."""

MODEL_ERROR = (1e-4, 2.5e-4)
"""Model-error floor (length m, angle rad) of the environment's identifier, added in quadrature
to every std it reports: the simulated joints give a little under load, so the true structure
fitted to the chain's noise-free poses stays off its true constants, an error no number of
samples removes.  Over the scripted agents' episodes on Linkage-v0, Scissors-v0 and Glasses-v0
that error's RMS is 0.092 mm and 0.0123 deg (random exploration on Glasses: 0.20 mm;
benchmarks/bench_model_error.py, record model_error.txt), rounded up here to 0.1 mm and
0.014 deg."""

Obs = dict[str, np.ndarray]
Act = dict[str, np.ndarray]


def linkage_env_of(env: gym.Env) -> LinkageEnv:
    """The :class:`LinkageEnv` under any wrappers; TypeError for any other environment."""
    base = env.unwrapped
    if not isinstance(base, LinkageEnv):
        raise TypeError(f"expected a kinexplore environment, got {type(base).__name__}")
    return base


class LinkageEnv(gym.Env[Obs, Act]):
    """
    ## Description

    Two planar 2-link arms rigidly grasp the two ends of an unknown serial linkage -- scissors,
    reading glasses, a telescoping rod, a rigid bar -- forming a closed chain (Kumar, Yun and
    Bajcsy, "Exploration of Unknown Mechanical Assemblies Through Manipulation", 1989).  The
    agent sees only the arms' own joint sensors.  It must move the chain so that the online
    identifier learns how many joints the object has (its mobility), what kind they are
    (revolute R or sliding P) and the object's constant kinematic parameters, without breaking
    anything -- and the sooner it is confidently right, the better.  Top-down plane, no gravity,
    SI units; pymunk physics.

    The mobility of the closed chain is m = 2r + p - 3 = p + 1 (r = 2 joints per arm, p hidden
    joints).  Each step the agent chooses the *primary actuator set* (PAS, section 3.2 of the
    paper): PAS joints are position-controlled along the commanded move (PD servo, torque
    limited), the others (SAS) exert zero torque.  Fewer PAS joints than m leave the chain
    loose: small random disturbances make it drift.  More than m over-constrain it: the servos
    fight the closure and efforts and interaction forces rise sharply.

    ## Action Space

    `Dict({"pas": MultiBinary(4), "move": Box(-1, 1, (4,), float32)})`.  Joint order: arm 1 q1,
    arm 1 q2, arm 2 q1, arm 2 q2.  `pas[k] = 1` makes joint k primary; `move[k]` is its
    commanded velocity as a fraction of the robot's `max_speed` (rad/s); moves of secondary
    joints are ignored.  Moves are clipped to [-1, 1]; NaN or inf raises `ValueError`.

    ## Observation Space

    A `Dict` (float32 unless noted), always inside its bounds and never NaN:

    | key             | shape | meaning                                                        |
    |-----------------|-------|----------------------------------------------------------------|
    | joint_pos       | (4,)  | measured joint angles (rad, wrapped to [-pi, pi]); q2 relative |
    | joint_vel       | (4,)  | measured joint rates (rad/s, clipped to +-10)                  |
    | joint_effort    | (4,)  | measured joint torques (N m), mean over the step               |
    | pas             | (4,)  | the partition in force (int8 MultiBinary)                      |
    | structure_probs | (n,)  | posterior over `candidates` (rigid, R, P, RR, RP, PR, ...)     |
    | estimate        | (7,)  | top structure's constants a0 a1 a2 theta0..theta3 (m, rad; 0   |
    |                 |       | where that structure has none)                                 |
    | std             | (7,)  | their standard deviations (10 = not identifiable yet)          |
    | residual        | (1,)  | RMS pose residual of the top structure's fit (m)               |

    The belief is the online identifier's posterior
    (:class:`~kinexplore.identification.online.OnlineIdentifier`), updated at every step from
    every pose so far; `n` (the number of candidates) depends on the constructor's arguments
    only, never on the hidden object.  The truth is never observed.  The public robot model is
    `env.unwrapped.robot` (bases, link lengths, forward kinematics, actuation and timing); the
    hidden truth is `env.unwrapped.linkage` with `env.unwrapped.dynamics` (agents may read
    `robot`, never `linkage` or `dynamics`).

    ## Rewards

    With e the posterior's estimate error in metres (the largest constant error of the top
    structure against the truth, angles through the angle lever 1 mm per 0.5 deg;
    `ERROR_CAP` = 0.25 m when the structure is wrong or there is no estimate), and
    load = max(F / damage_force, T / damage_torque) for the largest interaction force F (N)
    and torque T (N m) any substep of the step put through the object's joints and grasps:

        reward = accuracy + force + time + damage + identification
        accuracy = accuracy_weight * (e_before - e_after) / ERROR_CAP
        force    = -force_weight * min(load, 10)**2
        time     = -time_cost
        damage   = -damage_penalty if load > 1 else 0
        identification = +success_bonus at a confident identification that is right
                         -false_identification_penalty at one that is wrong

    The terms are in `info["reward_terms"]` and sum to the reward.  `accuracy` is dense (the
    belief changes every step the chain moves) and telescopes: over an episode it sums to
    accuracy_weight times the fraction of the initial error removed.

    ## Starting State

    The object's joints start near their nominal values (within 15 % of their range, uniform);
    the arms' joints solve the closure by inverse kinematics with both elbows away from their
    singular postures.  `Linkage-v0` draws a new random linkage at each reset.

    ## Episode End

    1. Termination: a *confident identification* -- the top structure's posterior is at least
       0.99 and every constant's std at most a third of its tolerance (1 mm, 0.5 deg)
       (`info["identified"]`), when `terminate_on_identified` (default True).  The harness
       then checks the truth: right structure and every constant within tolerance is a
       success, anything else a false identification.
    2. Termination: damage -- the first substep whose load exceeds 1 ends the step there
       (`info["damaged"]`); the damage penalty is paid.
    3. Truncation: physics failure -- a non-finite state, or constraint drift above
       `drift_tolerance` (m) or `angle_tolerance` (rad); `info["physics_failure"]` says which.
    4. Truncation: `max_episode_steps` (500 steps of 0.04 s by default, set at registration).

    ## Arguments

    - `linkage`: `"scissors"` (Example 1), `"glasses"` (Example 2), `"random"`, or a `Linkage`.
    - `structures`: structures the random generator draws from (default rigid, R, P, RR, RP, PR;
      add `"PP"` on request).
    - `candidates`: structures the identifier selects among (default: rigid, R, P, RR, RP, PR
      plus any other of `structures`; never chosen from the hidden object).
    - `noise`: a `SensorNoise`; `disturbance`: a `Disturbance`; `world`: a `WorldConfig` (time
      step, substeps, solver iterations, error_bias, damping); `physics`: an `ArmPhysics`
      (servo gains, torque limit, max joint speed).  Each also accepts a dict of its fields.
    - `damage_force` (N), `damage_torque` (N m): safety thresholds (the object's own, drawn
      at each reset, when `dynamics` has fragility; `env.unwrapped.damage_force` and
      `damage_torque` are the episode's, hidden like the linkage).
    - `dynamics`: a `HiddenDynamics` (:mod:`kinexplore.envs.dynamics`) or a dict of its parts:
      dry friction with stiction in every hidden joint, travel stops drawn from narrow to wide,
      fragility (damage thresholds drawn per object).  Off by default.  What a reset draws is
      `env.unwrapped.dynamics` (an `ObjectDynamics`, hidden truth like `linkage`).
    - `linkage_ranges`: a `LinkageRanges` (or dict): where `"random"` draws link lengths,
      offsets and grasp angles (default `Linkage-v0`'s).
    - `vision_noise`: `None` (blind, default) or (m, rad) std of a coarse vision reading: one
      noisy value for every constant slot a0 a1 a2 theta0..theta3 (the true value plus noise
      where the object has that constant, a random value where it has not, so the reading
      carries no joint count or type).  It is where each candidate's first fit starts; the
      observation never shows it.
    - `terminate_on_identified`: end the episode at a confident identification (default True).
    - `breakaway_evidence`: with friction, a joint that never gave counts as possibly stuck
      until loads that would break it loose (:mod:`~kinexplore.identification.online.evidence`);
      default True (False: the v0 tiers' judge, which took it for absent).
    - reward weights `accuracy_weight`, `force_weight`, `time_cost`, `damage_penalty`,
      `success_bonus`, `false_identification_penalty`.
    - `render_mode`: `None`, `"rgb_array"` or `"human"` (needs the `render` extra: pygame).

    ## Version History

    - v0: initial version (changed twice before the first release: see the CHANGELOG).
    - v1 (`LinkageFriction`, `LinkageHard`): where joints may stick, a joint that never gave
      is not claimed absent until the chain held loads that would have broken it loose.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(
        self,
        linkage: str | Linkage = "scissors",
        *,
        structures: tuple[str, ...] = DEFAULT_CANDIDATES,
        candidates: tuple[str, ...] | None = None,
        noise: SensorNoise | dict | None = None,
        disturbance: Disturbance | dict | None = None,
        damage_force: float = 150.0,
        damage_torque: float = 30.0,
        vision_noise: tuple[float, float] | None = None,
        dynamics: HiddenDynamics | dict | None = None,
        linkage_ranges: LinkageRanges | dict | None = None,
        world: WorldConfig | dict | None = None,
        physics: ArmPhysics | dict | None = None,
        robot: DualArmRobot | None = None,
        terminate_on_identified: bool = True,
        breakaway_evidence: bool = True,
        accuracy_weight: float = 10.0,
        force_weight: float = 0.1,
        time_cost: float = 0.01,
        damage_penalty: float = 10.0,
        success_bonus: float = 10.0,
        false_identification_penalty: float = 10.0,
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
        if candidates is None:
            candidates = DEFAULT_CANDIDATES + tuple(s for s in self.structures
                                                    if s not in DEFAULT_CANDIDATES)
        self.candidates = tuple(dict.fromkeys(parse_structure(s) for s in candidates))
        self.noise = coerce(noise, SensorNoise, "noise") or SensorNoise()
        self.disturbance = coerce(disturbance, Disturbance, "disturbance") or Disturbance()
        world = coerce(world, WorldConfig, "world") or WorldConfig()
        physics = coerce(physics, ArmPhysics, "physics") or ArmPhysics()
        self._thresholds = (float(damage_force), float(damage_torque))
        self.damage_force, self.damage_torque = self._thresholds
        self.dynamics_spec = coerce(dynamics, HiddenDynamics, "dynamics") or HiddenDynamics()
        self.linkage_ranges = (coerce(linkage_ranges, LinkageRanges, "linkage_ranges")
                               or LinkageRanges())
        if vision_noise is not None and (len(vision_noise) != 2 or min(vision_noise) < 0):
            raise ValueError(f"vision_noise must be (m, rad) >= 0, got {vision_noise}")
        self.vision_noise = vision_noise
        self.world_config, self.physics = world, physics
        self.robot = with_actuation(robot or default_robot(), physics, world.control_period)
        self.terminate_on_identified = bool(terminate_on_identified)
        self.weights = dict(accuracy=accuracy_weight, force=force_weight, time=time_cost,
                            damage=damage_penalty, success=success_bonus,
                            false_identification=false_identification_penalty)
        self.drift_tolerance, self.angle_tolerance = drift_tolerance, angle_tolerance
        self._relative_pose = RelativePose(self.robot)
        self.prior = PublicPrior.of(linkage, self.structures, self.linkage_ranges,
                                    self.dynamics_spec, self._thresholds, self.noise,
                                    self.disturbance)
        breakaway = self.prior.breakaway() if breakaway_evidence else None
        self._loads = SteadyLoad(self.noise.effort) if breakaway else None
        self.identifier = OnlineIdentifier(
            self.candidates, self._relative_pose.noise_scale(self.noise.position),
            model_error=MODEL_ERROR, breakaway=breakaway)
        self.render_mode = render_mode
        obs_space = observation_space(len(self.candidates), 2.0 * physics.torque_limit)
        self.action_space = action_space()  # type: ignore[assignment]  # a Dict of arrays
        self.observation_space = obs_space  # type: ignore[assignment]
        self._build_obs = ObservationBuilder(obs_space)
        self.linkage: Linkage | None = None
        self.dynamics: ObjectDynamics | None = None
        self.world: World | None = None
        self._renderer: Renderer | None = None  # made at the first render()

    # -- episode ------------------------------------------------------------------------------

    def _draw_linkage(self) -> tuple[Linkage, np.ndarray, np.ndarray]:
        rng = self.np_random
        spec = self.linkage_spec
        for _ in range(RANDOM_ATTEMPTS):
            if isinstance(spec, Linkage):
                linkage = spec
            elif spec == "random":
                linkage = random_linkage(rng, self.structures, self.linkage_ranges)
            else:
                linkage = PRESETS[spec]()
            linkage = draw_stops(rng, linkage, self.dynamics_spec.stops)
            try:
                arm_q, obj_q = solve_start(self.robot, linkage, rng)
            except StartConfigurationError:
                if spec != "random":
                    raise
                continue
            return linkage, arm_q, obj_q
        raise StartConfigurationError("no random linkage could be held by both arms")

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Obs, dict[str, Any]]:
        super().reset(seed=seed)
        self.linkage, arm_q, obj_q = self._draw_linkage()
        self.dynamics = dynamics = draw_dynamics(self.np_random, self.linkage,
                                                 self.dynamics_spec, self._thresholds)
        self.damage_force, self.damage_torque = dynamics.damage_force, dynamics.damage_torque
        friction = (tuple(zip(dynamics.friction, dynamics.stiction, strict=True))
                    if dynamics.has_friction else None)
        self.world = World(self.robot, self.physics, self.linkage, arm_q, obj_q,
                           self.world_config, friction)
        self.identifier.reset(self._vision_reading())
        self._error = self._posterior_error = ERROR_CAP
        self._error_of: Posterior | None = None
        self._pas = np.zeros(4, dtype=bool)
        self._identified = False
        self._drift = self._sim().closure_drift()
        if self._loads is not None:
            self._loads.reset()
        self._measure(np.zeros(4))
        self.identifier.add(self._pose, self._measured_pos, self._pose_cov)
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, self._info({}, failure="", damaged=False)

    def _sim(self) -> World:
        """The episode's world; RuntimeError before the first reset."""
        if self.world is None:
            raise RuntimeError("call reset() before step()")
        return self.world

    def _truth(self) -> Linkage:
        """The episode's hidden linkage (for the reward and the harness, never an agent)."""
        if self.linkage is None:
            raise RuntimeError("call reset() first")
        return self.linkage

    def _vision_reading(self) -> dict[str, float] | None:
        """A coarse vision reading of every constant slot (see the class docstring)."""
        if self.vision_noise is None:
            return None
        return vision_reading(self.np_random, self._truth().params, self.vision_noise)

    def step(self, action: Act) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        return self.conclude_step(*self._simulate(action))

    def _simulate(self, action: Act) -> tuple[np.ndarray, str]:
        """Push, step the physics (stopping at a damaging substep), check its health."""
        effort = self._sim().step(*self.command(action))
        return effort, self.physics_failure()

    # -- the parts of a step ------------------------------------------------------------------
    # step() is command(), the physics, physics_failure(), conclude_step(); the vector env
    # (kinexplore.envs.vector) runs the same parts with the physics of many envs batched.

    def command(self, action: Act) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
        """Parse the action and queue the step's push; return what :meth:`World.step` takes:
        the PAS flags, the commanded joint rates (rad/s) and the damage limits (N, N m)."""
        pas, move = parse_action(action)
        world = self._sim()
        world.kick(self.disturbance.draw(self.np_random, len(world.object_bodies),
                                         world.config.control_period))
        self._pas = pas
        return pas, move * self.physics.max_speed, (self.damage_force, self.damage_torque)

    def conclude_step(self, effort: np.ndarray, failure: str
                      ) -> tuple[Obs, float, bool, bool, dict[str, Any]]:
        """The step's result once the physics has run: its mean efforts (4,, N m) and
        :meth:`physics_failure`."""
        world = self._sim()
        if self._is_truncated(failure):
            terms = {"time": -self.weights["time"]}
            info = self._info(terms, failure=failure, damaged=False)
            return self._last_obs, float(sum(terms.values())), False, True, info
        damaged = world.damaged_substep is not None
        self._measure(effort)
        load = self._loads.read(*self._measured, self._pose_jac) if self._loads else None
        self.identifier.add(self._pose, self._measured_pos, self._pose_cov, load)
        self._identified = self.identifier.posterior.confident
        terms = self._rewards(damaged)
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        info = self._info(terms, failure="", damaged=damaged)
        return (obs, float(sum(terms.values())), self._is_terminated(damaged), False, info)

    def physics_failure(self) -> str:
        """Why the physics failed in the step just run ("" if it did not)."""
        world = self._sim()
        self._drift = (math.inf, math.inf)
        if not world.is_finite():
            return "non-finite state"
        drift, angle = self._drift = world.closure_drift()
        if drift > self.drift_tolerance:
            return f"closure drift {drift * 1e3:.2f} mm"
        if angle > self.angle_tolerance:
            return f"closure angle drift {angle:.3g} rad"
        return ""

    @property
    def partition(self) -> np.ndarray:
        """The partition in force (4,) bool, True = primary: the one the last step took."""
        return self._pas.copy()

    def load(self) -> float:
        """The step's load: the larger of its peak force and torque over their thresholds."""
        force, torque = self._sim().peak
        return max(force / self.damage_force, torque / self.damage_torque)

    def _rewards(self, damaged: bool) -> dict[str, float]:
        posterior = self.identifier.posterior
        if posterior is not self._error_of:  # a posterior's error is read once (the truth's)
            truth = self._truth()
            self._error_of, self._posterior_error = posterior, estimate_error(
                truth.structure, truth.x, posterior.structure, posterior.x())
        error = self._posterior_error
        w = self.weights
        identification = 0.0
        if self._identified:
            identification = (w["success"] if self.identification_right()
                              else -w["false_identification"])
        terms = {
            "accuracy": w["accuracy"] * (self._error - error) / ERROR_CAP,
            "force": -w["force"] * min(self.load(), 10.0) ** 2,
            "time": -w["time"],
            "damage": -w["damage"] if damaged else 0.0,
            "identification": identification,
        }
        self._error = error
        return terms

    def identification_right(self) -> bool:
        """Whether the posterior's top structure and estimate are right and within tolerance
        (the truth is read: for the reward and the harness, never for an agent)."""
        posterior = self.identifier.posterior
        truth = self._truth()
        return within_tolerance(truth.structure, truth.x, posterior.structure, posterior.x())

    @staticmethod
    def _is_truncated(failure: str) -> bool:
        """A physics failure truncates the episode (the step budget is the TimeLimit's)."""
        return bool(failure)

    def _is_terminated(self, damaged: bool) -> bool:
        return damaged or (self._identified and self.terminate_on_identified)

    def _measure(self, effort: np.ndarray) -> None:
        world = self._sim()
        self._measured_pos, vel, eff = self.noise.measure(
            self.np_random, world.joint_positions(), world.joint_velocities(), effort)
        self._measured = (vel, eff)
        self._pose, jac = self._relative_pose.with_jacobian(self._measured_pos)
        self._pose_jac = jac
        self._pose_cov = (self.noise.position**2 * (jac @ jac.T)
                          + POSE_NOISE_FLOOR**2 * np.eye(3))

    def _observe(self) -> Obs:
        vel, eff = self._measured
        obs = self._build_obs(self._measured_pos, vel, eff, self._pas,
                              self.identifier.slot_values())
        self._last_obs = obs
        return obs

    def _info(self, terms: dict[str, float], *, failure: str, damaged: bool) -> dict[str, Any]:
        drift, angle = self._drift
        posterior = self.identifier.posterior
        force, torque = self._sim().peak
        return {
            "reward_terms": dict(terms),
            "interaction_force": float(force),
            "interaction_torque": float(torque),
            "closure_drift": float(drift),
            "angle_drift": float(angle),
            "damaged": bool(damaged),
            "physics_failure": failure,
            "identified": bool(self._identified),
            "estimate_error": float(self._error),
            "belief_structure": posterior.structure,
            "belief_probability": float(posterior.probability),
            "n_samples": self.identifier.n_samples,
        }

    # -- rendering ----------------------------------------------------------------------------

    def render(self) -> np.ndarray | None:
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
