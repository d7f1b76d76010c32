"""Closure drift of sliding-joint linkages under sinusoidal exploration.

Run: python benchmarks/bench_slider_drift.py [--linkages 40] [--seed 7] [--steps 150]

For random P, RP and PR linkages (unseen: generator seed ``--seed``), the arm joints of a PAS
of size m swing sinusoidally (period 2 s) at several speeds; the largest closure error
(``info["closure_drift"]``) of each run is recorded.  Runs that end early (damage) are
counted apart.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import machine, save

from kinexplore.envs import random_linkage
from kinexplore.envs.linkage_env import LinkageEnv

AMPLITUDES = (0.3, 0.6, 1.0)  # normalized joint speed of the swing
PERIOD = 2.0  # s


def peak_drift(linkage, seed: int, steps: int, amplitude: float) -> float | None:
    """Largest closure drift (m) of one run, or None if the episode ended."""
    env = LinkageEnv(linkage, terminate_on_identified=False)
    env.reset(seed=seed)
    m = linkage.p + 1
    pas = np.array([1] * m + [0] * (4 - m), dtype=np.int8)
    phase = np.random.default_rng(0).uniform(0.0, 2 * np.pi, 4)
    dt = env.world_config.control_period
    worst = 0.0
    for i in range(steps):
        move = amplitude * np.sin(2 * np.pi * i * dt / PERIOD + phase)
        _, _, terminated, truncated, info = env.step({"pas": pas,
                                                      "move": move.astype(np.float32)})
        worst = max(worst, info["closure_drift"])
        if terminated or truncated:
            return None
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--linkages", type=int, default=40)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--steps", type=int, default=150)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    linkages = [random_linkage(rng, ("P", "RP", "PR")) for _ in range(args.linkages)]
    rows, lines = {}, [f"{args.linkages} random sliding linkages, {args.steps} steps each"]
    for amplitude in AMPLITUDES:
        peaks = [peak_drift(lk, i, args.steps, amplitude) for i, lk in enumerate(linkages)]
        done = np.array([p for p in peaks if p is not None]) * 1e3  # mm
        rows[str(amplitude)] = {"median_mm": float(np.median(done)), "max_mm": float(done.max()),
                                "above_0.1_mm": int(np.sum(done > 0.1)),
                                "ended_early": int(sum(p is None for p in peaks))}
        r = rows[str(amplitude)]
        lines.append(f"  swing {amplitude:.1f}: median {r['median_mm']:.3f} mm, max "
                     f"{r['max_mm']:.3f} mm, {r['above_0.1_mm']} above 0.1 mm, "
                     f"{r['ended_early']} ended early (damage)")
    save("slider_drift", {"machine": machine(), "seed": args.seed, "steps": args.steps,
                          "amplitudes": rows}, "\n".join(lines))


if __name__ == "__main__":
    main()
