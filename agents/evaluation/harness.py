"""One evaluation harness for every agent, scripted or learned, on the same seeded episodes.

The harness owns the environment and the hidden truth.  An agent is built from the public
robot model only (``factory(robot, seed=..., candidates=...)``) and sees nothing but
observations; its seed is :func:`~kinexplore.baselines.contract.agent_seed` of the episode
seed, a stream independent of the one the environment draws the linkage from.  The answer
scored is the environment's online identifier: an episode ends when it confidently identifies
the linkage (top structure at least 0.99, every constant's std at most a third of its
tolerance), and the harness checks that identification against the truth -- a
*success* when the structure is right, every constant within tolerance and nothing was damaged
before, a *false identification* otherwise.  An episode that ends without an identification
(damage, physics failure, the step budget) is a failure; its final posterior is still scored.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

from ...baselines.contract import Agent, AgentFactory, agent_seed
from ...envs.linkage_env import LinkageEnv, linkage_env_of
from ...identification.chain import chain_model
from ...identification.scoring import (
    POSITION_TOLERANCE,
    parameter_errors,
    within_tolerance,
)
from ..shield import ShieldedAgent
from .episode import Episode
from .privileged import PrivilegedAgentFactory, is_privileged

__all__ = ["Agent", "AgentFactory", "evaluate", "make_agent", "observation_copy",
           "play_episode", "public_factory_arguments", "run_episode", "score"]


def score(true_structure: str, truth: ArrayLike, structure: str | None,
          params: dict[str, float] | None) -> tuple[dict[str, float], float | None, float | None]:
    """Per-constant absolute errors and the worst length and angle errors (None if wrong)."""
    if structure is None or structure != true_structure or params is None:
        return {}, None, None
    model = chain_model(structure)
    est = [params[n] for n in model.param_names]
    err = parameter_errors(structure, est, truth) if model.n_params else np.zeros(0)
    errors = {n: float(e) for n, e in zip(model.param_names, err, strict=True)}
    lengths = [e for n, e in errors.items() if not n.startswith("theta")]
    angles = [e for n, e in errors.items() if n.startswith("theta")]
    return errors, (max(lengths) if lengths else 0.0), (max(angles) if angles else 0.0)


def public_factory_arguments(base: LinkageEnv) -> dict[str, Any]:
    """What the environment ``base`` (unwrapped) makes public to an agent factory, by the
    factory's keyword: its robot model (kinematics, actuation, timing), its identifier's
    candidate structures and its public prior (the distribution its objects are drawn from,
    never the draw).  The one list of it: :func:`make_agent` hands it to an in-process
    factory, the isolated runner (:mod:`.isolated`) pickles it to an agent's own process."""
    return {"robot": base.robot, "candidates": base.candidates, "prior": base.prior}


def make_agent(factory: AgentFactory | PrivilegedAgentFactory, env: gym.Env,
               seed: int) -> Agent:
    """An agent for the episode ``seed`` built from :func:`public_factory_arguments`, with
    the agent's own seed (:func:`~kinexplore.baselines.contract.agent_seed`), never the
    episode's.  A privileged factory (the oracle's) is handed the unwrapped environment
    instead: here, and only here."""
    base = linkage_env_of(env)
    if is_privileged(factory):
        return factory(base, seed=agent_seed(seed))
    public = public_factory_arguments(base)
    return cast(AgentFactory, factory)(public.pop("robot"), seed=agent_seed(seed), **public)


def observation_copy(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """A fresh copy of an observation for an agent: the environment's own dict and arrays stay
    the environment's, so nothing an agent reaches from what it is handed (its referrers
    included) leads back to the environment."""
    return {k: np.array(v, copy=True) for k, v in obs.items()}


def run_episode(factory: AgentFactory | PrivilegedAgentFactory, agent_name: str, env_id: str,
                seed: int, env_kwargs: dict | None = None, max_steps: int | None = None,
                video_dir: str | None = None) -> Episode:
    """Make the environment once, build the agent from what it makes public, play one seeded
    episode and score it against the hidden truth.

    With ``video_dir`` the episode is also recorded there as an mp4 (the ``render`` extra).
    """
    kwargs: dict[str, Any] = dict(env_kwargs or {})
    if video_dir is not None:
        kwargs["render_mode"] = "rgb_array"
    env = gym.make(env_id, **kwargs)
    if video_dir is not None:
        from ...envs.video import wrap_for_video

        env = wrap_for_video(env, video_dir, f"{agent_name}-{env_id}-seed{seed}")
    try:
        agent = make_agent(factory, env, seed)
        try:
            return play_episode(env, agent, agent_name, env_id, seed, max_steps)
        finally:
            close = getattr(agent, "close", None)  # an isolated agent hands its process back
            if callable(close):
                close()
    finally:
        env.close()


def play_episode(env: gym.Env, agent: Agent, agent_name: str, env_id: str, seed: int,
                 max_steps: int | None = None) -> Episode:
    """Play one episode on an environment that has been made (not yet reset).  The agent's
    ``predict`` gets back the state it returned the step before (None, with ``episode_start``
    True, on the first step), so a recurrent policy plays with its memory."""
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    base = linkage_env_of(env)
    truth = base._truth()  # read by the harness only, never handed to the agent
    agent.reset()
    budget = int(max_steps or (env.spec.max_episode_steps if env.spec else None) or 500)
    record = _Record()
    state: Any = None  # a recurrent policy's memory, threaded as SB3's evaluate_policy does
    episode_start = True
    terminated = truncated = False
    while record.steps < budget and not (terminated or truncated):
        action, state = agent.predict(observation_copy(obs), state=state,
                                      episode_start=episode_start, deterministic=True)
        episode_start = False
        obs, _, terminated, truncated, info = env.step(action)
        record.add(info)
    posterior = base.identifier.posterior
    errors, length, angle = score(truth.structure, truth.x, posterior.structure,
                                  posterior.estimate)
    identified = record.identified_step is not None
    right = within_tolerance(truth.structure, truth.x, posterior.structure, posterior.x())
    mobility = agent.found_mobility()
    if mobility is None and posterior.structure is not None:
        mobility = len(posterior.structure) + 1
    return Episode(
        env=env_id, agent=agent_name, seed=int(seed), true_structure=truth.structure,
        found_structure=posterior.structure,
        structure_probability=float(posterior.probability),
        true_mobility=truth.p + 1, found_mobility=mobility,
        identified_step=record.identified_step,
        success=identified and right and not record.damaged_before_identification,
        false_identification=identified and not right,
        damaged=record.damaged, param_errors=errors,
        param_std={n: float(v) for n, v in posterior.std.items()}, worst_length_error=length,
        worst_angle_error=angle, steps=record.steps, budget=budget,
        steps_to_tolerance=record.first_within, peak_force=record.peak_force,
        peak_torque=record.peak_torque, peak_drift=record.peak_drift,
        physics_failure=record.failure, wall_time=time.perf_counter() - t0,
        shielded=isinstance(agent, ShieldedAgent) or bool(getattr(agent, "shielded", False)),
        privileged=bool(getattr(agent, "privileged", False)),
        error_trace=record.errors, force_trace=record.forces,
    )


class _Record:
    """What an episode's infos add up to, step by step."""

    def __init__(self) -> None:
        self.steps = 0
        self.identified_step: int | None = None
        self.first_within: int | None = None
        self.damaged = False
        self.damaged_before_identification = False
        self.failure = ""
        self.peak_force = self.peak_torque = self.peak_drift = 0.0
        self.errors: list[float] = []
        self.forces: list[float] = []

    def add(self, info: dict[str, Any]) -> None:
        self.steps += 1
        self.peak_force = max(self.peak_force, float(info["interaction_force"]))
        self.peak_torque = max(self.peak_torque, float(info["interaction_torque"]))
        if math.isfinite(info["closure_drift"]):
            self.peak_drift = max(self.peak_drift, float(info["closure_drift"]))
        self.forces.append(float(info["interaction_force"]))
        error = float(info["estimate_error"])  # the harness, not an agent, reads the truth
        self.errors.append(error)
        if self.first_within is None and error <= POSITION_TOLERANCE:
            self.first_within = self.steps
        if info["damaged"]:
            self.damaged = True
            if self.identified_step is None:
                self.damaged_before_identification = True
        self.failure = self.failure or info["physics_failure"]
        if info["identified"] and self.identified_step is None:
            self.identified_step = self.steps


Job = tuple[str, AgentFactory | PrivilegedAgentFactory, str, int, dict | None, int | None,
            str | None]
"""(agent name, factory, env id, seed, env kwargs, max steps, video folder)."""


def _run_job(job: Job) -> Episode:
    """One job: the environment is made once and the agent built from it."""
    name, factory, env_id, seed, env_kwargs, max_steps, video_dir = job
    return run_episode(factory, name, env_id, seed, env_kwargs=env_kwargs, max_steps=max_steps,
                       video_dir=video_dir)


def evaluate(agents: dict[str, AgentFactory | PrivilegedAgentFactory], env_ids: list[str],
             episodes: int, seed: int = 0, progress: bool = True,
             env_kwargs: dict | None = None, max_steps: int | None = None,
             video_dir: str | None = None, *, workers: int = 1, backend: str = "local",
             address: str | None = None, finished: Sequence[Episode] = (),
             on_episode: Callable[[Episode], None] | None = None
             ) -> tuple[list[Episode], dict[str, Any]]:
    """Every agent on every environment for ``episodes`` seeds ``seed, seed+1, ...``.

    ``agents`` maps a name to a factory ``f(robot, seed=..., candidates=...)`` that receives
    only what the environment makes public (or to a privileged factory, handed the unwrapped
    environment by :func:`make_agent`).  With ``video_dir`` every episode is recorded there
    as an mp4.  ``workers``, ``backend`` and ``address`` choose how the episodes run (see
    :func:`~kinexplore.agents.evaluation.parallel.run_jobs`; the parallel backends need picklable
    factories); every backend gives the same episodes in the same order.  ``finished``:
    episodes of an earlier, interrupted run of the same evaluation, kept instead of played
    again (by agent, environment and seed); ``on_episode`` is called with each episode played
    as soon as it finishes.  Returns the episodes and their summary
    (:func:`~kinexplore.agents.evaluation.summary.summarize`).
    """
    from .parallel import run_jobs
    from .summary import summarize

    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    jobs = [(name, factory, env_id, seed + k, env_kwargs, max_steps, video_dir)
            for env_id in env_ids for name, factory in agents.items() for k in range(episodes)]
    kept = {(e.agent, e.env, e.seed): e for e in finished}
    played = run_jobs(_run_job, [job for job in jobs if (job[0], job[2], job[3]) not in kept],
                      workers=workers, backend=backend, address=address, progress=progress,
                      desc="evaluate", on_result=on_episode,
                      describe=lambda job: f"{job[0]} on {job[2].split('/')[-1]}")
    kept.update({(e.agent, e.env, e.seed): e for e in played})
    results = [kept[job[0], job[2], job[3]] for job in jobs]
    return results, summarize(results)

