"""Env-steps per second of the native vector env at N = 1, 4, 16 against one plain env, in one
run, and where a step's time goes.

Run: python benchmarks/bench_vector_env.py [--env kinexplore/Linkage-v0] [--steps 150]
    [--rounds 3] [--train-steps 2048]

Every env of every configuration takes ``--steps`` steps with random actions from a seeded
action space (episodes reset as they end; the vector env autoresets), so that all envs are at
the same stages of their episodes: the identifier's cost grows along an episode, and a budget
of env-steps shared by more envs would favour them.  Peers, in one run:
one plain ``gym.make`` env, and for each N the N plain envs the vector env is equivalent to
(seeds ``seed + i``, the same actions, so the same trajectories) stepped one after the other.
Time spent in the physics (``World.step``, ``WorldBatch.step``), in the online identifier
(``OnlineIdentifier.add``) and in its rare events (``identifier_clocks.py``) is clocked, so
that the record shows what bounds the vector env's gain: the identifier stays per env, and
even a belief whose per-sample path were batched for free would leave each env its rare
events.  The configurations run in ``--rounds`` interleaved rounds
and each keeps its fastest (the machine is shared).  Two more tables: the physics alone
(``WorldBatch.step`` against ``World.step`` on the same worlds and commands, where the batch
starts to pay), and PPO's training frames per second with 4 envs in a DummyVecEnv, a
SubprocVecEnv and the native vector env: the native env's worth is measured against the
subprocesses a trainer would otherwise use, not against one env (on one core, batching cannot
share the identifier, which stays per env).  Records benchmarks/results/vector_env.{json,txt}.
"""

from __future__ import annotations

import argparse
import functools
import os
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
from common import CallTimer, save, stamp, stamp_line, time_calls
from identifier_clocks import rare_event_clock

import kinexplore  # noqa: F401  (registers the environments)
from kinexplore.envs.vector import LinkageVectorEnv
from kinexplore.envs.world import World
from kinexplore.envs.world_batch import WorldBatch
from kinexplore.identification.online import OnlineIdentifier

SIZES = (1, 4, 16)
"""Numbers of envs in the vector env (issue 14 asks for 16)."""

PHYSICS_SIZES = (1, 4, 8, 16)
"""Numbers of worlds of the physics-only table (around the batch's break-even)."""

PHYSICS_STEPS = 40
"""Control steps of each physics-only measurement (0.04 s each)."""

TRAIN_ENVS = 4
"""Envs of the training table (the 4 that trained the shipped model)."""

CLOCKS: dict[str, list[CallTimer]] = {"physics": [], "identifier": [], "rare_events": []}
"""The wall-time timers of each part of a step, filled by :func:`clocked`."""


def clocked(owner: type, name: str, clock: str) -> None:
    """Add the wall time of every call of ``owner.name`` to ``CLOCKS[clock]``."""
    CLOCKS[clock].append(time_calls(owner, name, time.perf_counter))


def clock_seconds(clock: str) -> float:
    return sum(timer.seconds for timer in CLOCKS[clock])


def measure(run: Callable[[], int]) -> dict[str, float]:
    """Env-steps per second of ``run`` (which returns the env-steps it took), and its seconds
    per env-step in the physics and in the identifier."""
    for timer in (t for timers in CLOCKS.values() for t in timers):
        timer.seconds = 0.0
    start, cpu = time.perf_counter(), time.process_time()
    steps = run()
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {"env_steps": steps, "seconds": wall, "env_steps_per_s": steps / wall,
            "env_steps_per_cpu_s": steps / cpu,
            "physics_ms_per_step": 1e3 * clock_seconds("physics") / steps,
            "identifier_ms_per_step": 1e3 * clock_seconds("identifier") / steps,
            "rare_events_ms_per_step": 1e3 * clock_seconds("rare_events") / steps}


def plain_envs(env_id: str, n: int, seed: int, steps: int) -> int:
    """n plain envs stepped one after the other with the vector env's seeds and actions."""
    envs = [gym.make(env_id) for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    space = gym.vector.utils.batch_space(envs[0].action_space, n)
    space.seed(seed)
    done = [False] * n
    for _ in range(steps):
        actions = gym.vector.utils.iterate(space, space.sample())
        for i, (env, action) in enumerate(zip(envs, actions, strict=True)):
            if done[i]:
                env.reset()
                done[i] = False
            else:
                _, _, terminated, truncated, _ = env.step(action)
                done[i] = terminated or truncated
    return steps * n


def vector_env(env_id: str, n: int, seed: int, steps: int) -> int:
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    assert isinstance(venv, LinkageVectorEnv)
    venv.reset(seed=seed)
    venv.action_space.seed(seed)
    for _ in range(steps):
        venv.step(venv.action_space.sample())
    venv.close()
    return steps * n


def physics_only(env_id: str, n: int, seed: int, batched: bool) -> float:
    """Seconds per env-step of the physics alone: n worlds driven by fixed random commands,
    through one WorldBatch or each by its World.step."""
    envs = [gym.make(env_id, damage_force=1e9, damage_torque=1e9).unwrapped for _ in range(n)]
    for i, env in enumerate(envs):
        env.reset(seed=seed + i)
    worlds = [env.world for env in envs]
    rng = np.random.default_rng(seed)
    pas = rng.integers(0, 2, (n, 4)).astype(bool)
    velocity = rng.uniform(-0.3, 0.3, (n, 4))  # rad/s: slow, so that no chain strays
    limits = np.full((n, 2), 1e9)
    batch = WorldBatch()
    start = time.perf_counter()
    for _ in range(PHYSICS_STEPS):
        if batched:
            batch.step(worlds, pas, velocity, limits)
        else:
            for world, p, v in zip(worlds, pas, velocity, strict=True):
                world.step(p, v, (1e9, 1e9))
    return (time.perf_counter() - start) / (PHYSICS_STEPS * n)


def training_fps(env_id: str, vec_env: str, steps: int, seed: int) -> float:
    """PPO frames per second of ``kinexplore train``'s vector env ``vec_env`` (4 envs)."""
    import torch
    from bench_train_fps import learn_fps

    from kinexplore.agents.training.train import make_vec_env
    from kinexplore.agents.training.train_config import load_config

    torch.set_num_threads(1)
    config = load_config(None, {"env": env_id, "n_envs": TRAIN_ENVS, "vec_env": vec_env,
                                "seed": seed})
    return learn_fps(make_vec_env(config), steps, config, seed)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="kinexplore/Linkage-v0")
    parser.add_argument("--steps", type=int, default=150, help="steps of every env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--train-steps", type=int, default=2048,
                        help="PPO steps of each training measurement (0 skips the table)")
    args = parser.parse_args()
    load = os.getloadavg()
    configurations: dict[str, Callable[[], int]] = {
        "one plain env": functools.partial(plain_envs, args.env, 1, args.seed, args.steps)}
    for n in SIZES:
        configurations[f"vector env, N={n}"] = functools.partial(
            vector_env, args.env, n, args.seed, args.steps)
        configurations[f"{n} plain envs, one after the other"] = functools.partial(
            plain_envs, args.env, n, args.seed, args.steps)
    physics_rows = [(n, batched) for n in PHYSICS_SIZES for batched in (False, True)]
    physics: dict[str, float] = {}
    train: dict[str, float] = {}
    runs: dict[str, dict[str, float]] = {}
    for _ in range(args.rounds):
        for n, batched in physics_rows:  # before the clocks wrap the steps
            key = f"{n} worlds, {'WorldBatch.step' if batched else 'World.step each'}"
            physics[key] = min(physics.get(key, np.inf),
                               physics_only(args.env, n, args.seed, batched))
        for kind in ("dummy", "subproc", "native") if args.train_steps else ():
            train[kind] = max(train.get(kind, 0.0),
                              training_fps(args.env, kind, args.train_steps, args.seed))
    clocked(World, "step", "physics")
    clocked(WorldBatch, "step", "physics")
    clocked(OnlineIdentifier, "add", "identifier")
    with rare_event_clock(time.perf_counter) as rare:
        CLOCKS["rare_events"].append(rare)
        for _ in range(args.rounds):
            for name, run in configurations.items():
                result = measure(run)
                if name not in runs or (result["env_steps_per_s"]
                                        > runs[name]["env_steps_per_s"]):
                    runs[name] = result
    one = runs["one plain env"]["env_steps_per_s"]
    lines = [f"{args.env}, random actions, {args.steps} steps of every env, fastest of "
             f"{args.rounds} rounds",
             f"{'configuration':<38} {'steps/s':>8} {'vs one env':>10} {'per CPU s':>9} "
             f"{'physics ms':>10} {'identifier ms':>13}"]
    for name, r in runs.items():
        lines.append(f"{name:<38} {r['env_steps_per_s']:8.1f} "
                     f"{r['env_steps_per_s'] / one:9.2f}x {r['env_steps_per_cpu_s']:9.1f} "
                     f"{r['physics_ms_per_step']:10.3f} {r['identifier_ms_per_step']:13.3f}")
    vector16, plain16 = runs["vector env, N=16"], runs["16 plain envs, one after the other"]
    sixteen = vector16["env_steps_per_s"] / one
    fair = {clock: vector16[clock] / plain16[clock]
            for clock in ("env_steps_per_s", "env_steps_per_cpu_s")}
    step_ms = 1e3 / plain16["env_steps_per_s"]
    bound = step_ms / plain16["identifier_ms_per_step"]
    no_physics = step_ms / (step_ms - plain16["physics_ms_per_step"])
    per_env = step_ms - plain16["physics_ms_per_step"] - (
        plain16["identifier_ms_per_step"] - plain16["rare_events_ms_per_step"])
    batched_belief = step_ms / per_env
    peers = {n: runs[f"vector env, N={n}"]["env_steps_per_s"]
             / runs[f"{n} plain envs, one after the other"]["env_steps_per_s"] for n in SIZES}
    lines += [
        f"16 envs against one env: {sixteen:.2f}x against seed {args.seed}'s env; against one "
        f"env over the same 16 seeds (16 plain envs one after the other) "
        f"{fair['env_steps_per_s']:.2f}x in wall time, {fair['env_steps_per_cpu_s']:.2f}x in "
        "CPU time",
        "vector env against the same envs stepped one after the other (same trajectories): "
        + ", ".join(f"N={n} {r:.2f}x" for n, r in peers.items()),
        f"one env's step over those 16 seeds: {step_ms:.2f} ms, of which physics "
        f"{plain16['physics_ms_per_step']:.2f} ms and the online identifier "
        f"{plain16['identifier_ms_per_step']:.2f} ms (per env, not batched)",
        f"bounds on one core: physics free -> {no_physics:.2f}x; everything but the identifier "
        f"free -> {bound:.2f}x; physics and the identifier's per-sample path free, its rare "
        f"events ({plain16['rare_events_ms_per_step']:.2f} ms: first fits, restarts, checks, "
        f"relinearizations) and the rest per env -> {batched_belief:.2f}x",
        f"load average (1 min) at the start and end: {load[0]:.2f}, {os.getloadavg()[0]:.2f} "
        f"on {os.cpu_count()} CPUs",
    ]
    lines += ["", f"physics alone ({PHYSICS_STEPS} steps, fixed random commands): ms per "
              "env-step"]
    for n in PHYSICS_SIZES:
        each = physics[f"{n} worlds, World.step each"]
        batch = physics[f"{n} worlds, WorldBatch.step"]
        lines.append(f"  {n:2d} worlds: World.step each {1e3 * each:.3f}, WorldBatch.step "
                     f"{1e3 * batch:.3f} ({each / batch:.2f}x)")
    if train:
        lines += ["", f"PPO training fps, {TRAIN_ENVS} envs, {args.train_steps} steps, 1 torch "
                  "thread (kinexplore train's --vec-env): "
                  + ", ".join(f"{k} {v:.0f}" for k, v in train.items())
                  + f"; native / subproc {train['native'] / train['subproc']:.2f}x"]
    lines.append(stamp_line(stamp("gymnasium", "pymunk", "numpy", "stable_baselines3")))
    payload = {"env": args.env, "steps_per_env": args.steps, "seed": args.seed,
               "runs": runs, "sixteen_over_one": sixteen,
               "sixteen_over_one_same_seeds": fair,
               "load_average": [load[0], os.getloadavg()[0]],
               "vector_over_same_plain_envs": {str(n): r for n, r in peers.items()},
               "bound_physics_free": no_physics, "bound_identifier_only": bound,
               "bound_batched_belief_rare_events_per_env": batched_belief,
               "physics_only_s_per_env_step": physics, "training_fps": train,
               "stamp": stamp("gymnasium", "pymunk", "numpy", "stable_baselines3")}
    save("vector_env", payload, "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
