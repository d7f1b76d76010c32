"""Parallel evaluation: the same episodes serial, in 2 local worker processes and on a local Ray.

Every ratio is measured in one run, on the same jobs: each scripted agent of ``--agents`` on
``--episodes`` seeded episodes of Scissors-v0 (full length unless ``--max-steps``).  The wall
time of ``--workers 2`` includes starting its processes; Ray's start is timed on its own and
left out of its evaluation time (a cluster is started once for many evaluations).  The episodes
of the three runs are compared record by record (all but ``wall_time``).

A control in the same run, before the evaluations and after them: a pure-Python loop of fixed
length, twice in this process and once in each of 2 worker processes (started beforehand).  Its
ratio is what the machine gives two processes at that moment: near 2 on 2 idle cores, near 1
when other sessions hold the cores (with the kernel's autogroup scheduling CPU time is shared
between sessions first), and it bounds the evaluation's ratios.

Usage::

    python benchmarks/bench_parallel.py [--episodes 4] [--max-steps N] [--no-ray]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from kinexplore.agents.evaluation.harness import evaluate
from kinexplore.baselines.agents import SCRIPTED_AGENTS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import save, stamp, stamp_line  # noqa: E402

ENV_ID = "kinexplore/Scissors-v0"
AGENTS = ("paper-pipeline", "random")
WORKERS = 2
"""Local worker processes: the 2 cores of the machine the goal (>= 1.5x) is stated for."""


CONTROL_LOOP = 20_000_000
"""Iterations of the control loop (a few seconds of one core)."""


def burn(n: int) -> float:
    """The control's job: ``n`` iterations of integer arithmetic (one core, no memory)."""
    total = 0
    for i in range(n):
        total += i * i
    return float(total)


def control() -> tuple[float, float]:
    """Wall time of the control loop ``WORKERS`` times serially, and once in each of
    ``WORKERS`` processes (their start-up excluded: a first tiny job starts them)."""
    t0 = time.perf_counter()
    for _ in range(WORKERS):
        burn(CONTROL_LOOP)
    t_serial = time.perf_counter() - t0
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(WORKERS, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(burn, [1] * WORKERS))
        t0 = time.perf_counter()
        list(pool.map(burn, [CONTROL_LOOP] * WORKERS))
        t_pool = time.perf_counter() - t0
    return t_serial, t_pool


def records(episodes) -> list[dict]:
    """What must agree between runs: every field but the wall time, traces included."""
    return [{**{k: v for k, v in e.public().items() if k != "wall_time"},
             "error_trace": e.error_trace, "force_trace": e.force_trace} for e in episodes]


def timed(**options) -> tuple[list, float]:
    t0 = time.perf_counter()
    episodes, _ = evaluate(options.pop("agents"), [ENV_ID], options.pop("episodes"), seed=0,
                           progress=sys.stderr.isatty(), **options)
    return episodes, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4, help="episodes per agent")
    parser.add_argument("--max-steps", type=int, help="episode length (default: the env's)")
    parser.add_argument("--agents", nargs="+", default=list(AGENTS), choices=SCRIPTED_AGENTS)
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    args = parser.parse_args()
    if args.episodes < 1 or (args.max_steps is not None and args.max_steps < 1):
        parser.error("--episodes and --max-steps must be positive")
    agents = {name: SCRIPTED_AGENTS[name] for name in args.agents}
    env_kwargs = {"max_episode_steps": args.max_steps} if args.max_steps else None
    common = {"agents": agents, "episodes": args.episodes, "env_kwargs": env_kwargs}
    record = {"stamp": stamp("gymnasium", "pymunk", "ray"), "load_average_1min_at_start":
              os.getloadavg()[0], "env": ENV_ID, "agents": list(agents),
              "episodes_per_agent": args.episodes, "max_steps": args.max_steps}
    c_serial, c_pool = control()
    record.update({"control_before": {"serial_s": c_serial, "workers_s": c_pool,
                                      "speedup": c_serial / c_pool}})
    serial, t_serial = timed(**common)
    local, t_local = timed(**common, workers=WORKERS)
    record.update({"serial_s": t_serial, "workers": WORKERS, "workers_s": t_local,
                   "workers_speedup": t_serial / t_local,
                   "workers_same_episodes": records(local) == records(serial)})
    lines = [f"Parallel evaluation on {ENV_ID}: {len(agents)} agents x {args.episodes} episodes "
             f"({len(serial)} jobs, {serial[0].steps if args.max_steps else 'full-length'} "
             f"steps), one run",
             stamp_line(record["stamp"]),
             f"load average (1 min) at start: {record['load_average_1min_at_start']:.2f}",
             f"control before (pure-Python loop, {WORKERS} jobs): serial {c_serial:.1f} s, "
             f"{WORKERS} processes {c_pool:.1f} s: {c_serial / c_pool:.2f}x (what the machine "
             f"gave {WORKERS} processes)",
             f"  serial                  {t_serial:7.1f} s",
             f"  --workers {WORKERS}             {t_local:7.1f} s  {t_serial / t_local:5.2f}x  "
             f"same episodes: {record['workers_same_episodes']}"]
    if not args.no_ray:
        import ray

        t0 = time.perf_counter()
        ray.init(num_cpus=WORKERS, include_dashboard=False, log_to_driver=False)
        t_start = time.perf_counter() - t0
        try:
            on_ray, t_ray = timed(**common, backend="ray")
        finally:
            ray.shutdown()
        record.update({"ray_start_s": t_start, "ray_cpus": WORKERS, "ray_s": t_ray,
                       "ray_speedup": t_serial / t_ray,
                       "ray_same_episodes": records(on_ray) == records(serial)})
        lines.append(f"  --backend ray ({WORKERS} CPUs) {t_ray:7.1f} s  {t_serial / t_ray:5.2f}x  "
                     f"same episodes: {record['ray_same_episodes']}  (Ray's start, "
                     f"{t_start:.1f} s, not counted)")
    c_serial, c_pool = control()
    record["control_after"] = {"serial_s": c_serial, "workers_s": c_pool,
                               "speedup": c_serial / c_pool}
    lines.append(f"control after: serial {c_serial:.1f} s, {WORKERS} processes {c_pool:.1f} s: "
                 f"{c_serial / c_pool:.2f}x")
    save("parallel", record, "\n".join(lines))


if __name__ == "__main__":
    main()
