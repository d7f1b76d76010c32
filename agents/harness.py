"""One evaluation harness for every agent, scripted or learned, on the same seeded episodes.

The harness owns the environment and the hidden truth.  An agent is built from the public
robot model only and sees nothing but observations; its answer (mobility, structure,
constants) comes from its ``report()`` or, for agents without one (learned policies), from the
environment's identification back end as published in the observation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import gymnasium as gym
import numpy as np

from ..identification import chain_model
from ..identification.kinematics import DualArmRobot

POSITION_TOLERANCE = 1e-3  # m
ANGLE_TOLERANCE = np.radians(0.5)  # rad
TRACE_EVERY = 1
"""Steps between two samples of an agent's error trace.  Every step: steps to tolerance are then
counted to the step, and every agent's estimate is asked for as often (a scripted agent refits
when asked; with a 10-step trace, one that also asked itself every step refitted on another
schedule than one that did not, which moved its steps to tolerance by up to 25)."""

AgentFactory = Callable[[DualArmRobot, int], object]


@dataclass
class Episode:
    """The scores of one episode (SI units; errors are absolute, angles modulo 2 pi)."""

    env: str
    agent: str
    seed: int
    true_structure: str
    found_structure: str | None
    true_mobility: int
    found_mobility: int | None
    param_errors: dict[str, float]
    worst_length_error: float | None
    worst_angle_error: float | None
    steps: int
    steps_to_tolerance: int | None
    peak_force: float
    peak_torque: float
    peak_drift: float  # m: the largest closure error of the simulated chain (physics health)
    damaged: bool
    physics_failure: str
    wall_time: float
    exploration_start: int | None = None
    trace: list[tuple[int, float | None, float | None]] = field(default_factory=list)
    force_trace: list[float] = field(default_factory=list)

    def public(self) -> dict:
        """The JSON record (without the traces)."""
        d = asdict(self)
        d.pop("trace")
        d.pop("force_trace")
        return d


def score(truth_structure: str, truth_x: np.ndarray, structure: str | None,
          params: dict[str, float] | None) -> tuple[dict[str, float], float | None, float | None]:
    """Per-constant absolute errors and the worst length and angle errors (None if wrong)."""
    if structure is None or structure != truth_structure or not params:
        return {}, None, None
    model = chain_model(structure)
    est = np.array([params[n] for n in model.param_names])
    err = model.parameter_errors(est, truth_x, angle_scale=POSITION_TOLERANCE / ANGLE_TOLERANCE)
    errors = {n: float(e) for n, e in zip(model.param_names, err, strict=True)}
    lengths = [e for n, e in errors.items() if not n.startswith("theta")]
    angles = [e for n, e in errors.items() if n.startswith("theta")]
    return errors, (max(lengths) if lengths else 0.0), (max(angles) if angles else 0.0)


WRONG_STRUCTURE_MM = 250.0
"""Score (mm) of a wrong or missing structure in single-number summaries and plots."""


def error_mm(length: float | None, angle: float | None) -> float:
    """One number for an answer: the worst error in mm, angles counted at the tolerance ratio
    (0.5 deg as 1 mm); ``WRONG_STRUCTURE_MM`` if the structure is wrong."""
    if length is None:
        return WRONG_STRUCTURE_MM
    return float(max(length / POSITION_TOLERANCE, (angle or 0.0) / ANGLE_TOLERANCE))


def _within(length: float | None, angle: float | None) -> bool:
    return length is not None and length <= POSITION_TOLERANCE and angle <= ANGLE_TOLERANCE


def belief_answer(env: gym.Env, obs: dict) -> tuple[str | None, dict[str, float]]:
    """The environment back end's published answer, read from the observation."""
    from ..envs.belief import PARAM_SLOTS

    candidates = env.unwrapped.candidates
    probs = np.asarray(obs["structure_probs"], dtype=float)
    if not np.any(probs > 0) or np.allclose(probs, probs[0]):
        return None, {}
    structure = candidates[int(np.argmax(probs))]
    slots = dict(zip(PARAM_SLOTS, np.asarray(obs["estimate"], dtype=float), strict=True))
    return structure, {n: slots[n] for n in chain_model(structure).param_names}


def run_episode(agent, agent_name: str, env_id: str, seed: int,
                env_kwargs: dict | None = None, max_steps: int | None = None) -> Episode:
    """Play one seeded episode and score the agent's answer against the hidden truth."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return _play(env, agent, agent_name, env_id, seed, max_steps)
    finally:
        env.close()


def _play(env, agent, agent_name, env_id, seed, max_steps) -> Episode:
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    truth = env.unwrapped.linkage  # read by the harness only, never handed to the agent
    truth_x = truth.x
    if hasattr(agent, "reset"):
        agent.reset()
    episode_start = True
    steps, first_ok = 0, None
    peak_force = peak_torque = peak_drift = 0.0
    damaged, failure = False, ""
    trace, force_trace = [], []
    limit = max_steps or env.spec.max_episode_steps or 500
    reporter = getattr(agent, "current_estimate", None)
    while steps < limit:
        action, _ = agent.predict(obs, state=None, episode_start=episode_start,
                                  deterministic=True)
        episode_start = False
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        peak_force = max(peak_force, info["interaction_force"])
        peak_torque = max(peak_torque, info["interaction_torque"])
        if math.isfinite(info["closure_drift"]):
            peak_drift = max(peak_drift, info["closure_drift"])
        force_trace.append(float(info["interaction_force"]))
        damaged = damaged or bool(info["damaged"])
        failure = failure or info["physics_failure"]
        if steps % TRACE_EVERY == 0 or terminated or truncated:
            if reporter is not None:
                est = reporter()
                structure, params = (est.structure, est.params) if est else (None, {})
            else:
                structure, params = belief_answer(env, obs)
            _, length, angle = score(truth.structure, truth_x, structure, params)
            trace.append((steps, length, angle))
            if first_ok is None and _within(length, angle):
                first_ok = steps
        if terminated or truncated:
            break
    if hasattr(agent, "report"):
        rep = agent.report()
        structure, params, mobility = rep.structure, rep.params, rep.mobility
    else:
        (structure, params), mobility = belief_answer(env, obs), None
        if structure is not None:
            mobility = len(structure) + 1
    errors, length, angle = score(truth.structure, truth_x, structure, params)
    if not _within(length, angle):
        first_ok = None  # the final answer must be within tolerance for the count to stand
    return Episode(
        env=env_id, agent=agent_name, seed=int(seed), true_structure=truth.structure,
        found_structure=structure, true_mobility=truth.p + 1, found_mobility=mobility,
        param_errors=errors, worst_length_error=length, worst_angle_error=angle, steps=steps,
        steps_to_tolerance=first_ok, peak_force=float(peak_force),
        peak_torque=float(peak_torque), peak_drift=float(peak_drift), damaged=damaged,
        physics_failure=failure,
        wall_time=time.perf_counter() - t0, trace=trace, force_trace=force_trace,
        exploration_start=getattr(agent, "exploration_start", None),
    )


def summarize(episodes: list[Episode]) -> dict:
    """Per (agent, env) aggregates: rates, median errors and steps, peak force, damage."""
    groups: dict[tuple[str, str], list[Episode]] = {}
    for e in episodes:
        groups.setdefault((e.agent, e.env), []).append(e)
    rows = []
    for (agent, env), eps in groups.items():
        n = len(eps)
        worst_len = [e.worst_length_error for e in eps if e.worst_length_error is not None]
        worst_ang = [e.worst_angle_error for e in eps if e.worst_angle_error is not None]
        reached = [e.steps_to_tolerance for e in eps if e.steps_to_tolerance is not None]
        rows.append({
            "agent": agent, "env": env, "episodes": n,
            "mobility_right": sum(e.found_mobility == e.true_mobility for e in eps) / n,
            "structure_right": sum(e.found_structure == e.true_structure for e in eps) / n,
            "median_worst_length_error_m": float(np.median(worst_len)) if worst_len else None,
            "median_worst_angle_error_rad": float(np.median(worst_ang)) if worst_ang else None,
            "within_tolerance": sum(e.steps_to_tolerance is not None for e in eps) / n,
            "median_steps_to_tolerance": float(np.median(reached)) if reached else None,
            "peak_force_n": max(e.peak_force for e in eps),
            "damaged": sum(e.damaged for e in eps),
            "peak_drift_m": max(e.peak_drift for e in eps),
            "physics_failures": sum(bool(e.physics_failure) for e in eps),
            "wall_time_s": float(sum(e.wall_time for e in eps)),
        })
    return {"rows": rows}


def format_table(summary: dict) -> str:
    head = (f"{'agent':<15} {'env':<24} {'n':>3} {'mob':>5} {'struct':>6} {'len mm':>8} "
            f"{'ang deg':>8} {'in tol':>6} {'steps':>6} {'peak N':>7} {'dmg':>4}")
    lines = [head, "-" * len(head)]

    def fmt(v, scale=1.0, width=8, digits=3):
        return f"{'-':>{width}}" if v is None else f"{v * scale:{width}.{digits}f}"

    for r in summary["rows"]:
        lines.append(
            f"{r['agent']:<15} {r['env']:<24} {r['episodes']:>3} {r['mobility_right']:5.0%} "
            f"{r['structure_right']:6.0%} {fmt(r['median_worst_length_error_m'], 1e3)} "
            f"{fmt(r['median_worst_angle_error_rad'], 180 / np.pi)} "
            f"{r['within_tolerance']:6.0%} {fmt(r['median_steps_to_tolerance'], 1, 6, 0)} "
            f"{r['peak_force_n']:7.1f} {r['damaged']:>4}")
    lines.append("mob/struct: share of episodes with the mobility/structure right; len/ang: "
                 "median worst error of the constants (right structure only); in tol: share "
                 "ending within 1 mm / 0.5 deg; steps: median steps to reach it.")
    return "\n".join(lines)




def evaluate(agents: dict[str, object], env_ids: list[str], episodes: int, seed: int = 0,
             progress: bool = True, env_kwargs: dict | None = None, *, workers: int = 1,
             backend: str = "local", address: str | None = None):
    """Every agent on every environment for ``episodes`` seeds ``seed, seed+1, ...``.

    ``agents`` maps a name to a factory ``f(robot, seed=...)`` that receives only the public
    robot model.  ``workers``, ``backend`` and ``address`` choose how the episodes run (see
    :func:`~kinexplore.agents.parallel.run_jobs`; the parallel backends need picklable
    factories); every backend gives the same episodes in the same order.  Returns the episodes
    and their summary.
    """
    from .parallel import run_jobs

    jobs = [(name, agents[name], env_id, seed + k, env_kwargs) for env_id in env_ids
            for name in agents for k in range(episodes)]
    results = run_jobs(_run_job, jobs, workers=workers, backend=backend, address=address,
                       progress=progress, desc="evaluate",
                       describe=lambda job: f"{job[0]} on {job[2].split('/')[-1]}")
    return results, summarize(results)


def _run_job(job: tuple) -> Episode:
    """One evaluation job ``(name, factory, env_id, seed, env_kwargs)``: build the agent from
    the public robot model and play its episode."""
    name, factory, env_id, s, env_kwargs = job
    agent = factory(public_robot(env_id, env_kwargs), seed=s)
    return run_episode(agent, name, env_id, s, env_kwargs)


def public_robot(env_id: str, env_kwargs: dict | None = None) -> DualArmRobot:
    """The robot model an agent may read: ``env.unwrapped.robot``, nothing else."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        robot = env.unwrapped.robot
    finally:
        env.close()
    if not isinstance(robot, DualArmRobot):  # pragma: no cover - defensive
        raise TypeError("the environment's public robot model must be a DualArmRobot")
    return robot
