"""Are the reported standard deviations honest, and does structure selection pick the truth?

Run: python benchmarks/bench_calibration.py [--chains 40] [--runs 60]

1. Calibration: for rigid, R and RR chains with random parameters (never seen by the tests),
   300 samples at 1 mm / 1 mrad, noise scale *estimated* from the residuals.  Over ``--runs``
   noisy repetitions per chain: the spread of error / reported std (1.0 is honest) and the mean
   reported std divided by the true spread of the estimates (must lie within 0.6 .. 1.4), and
   the worst |error| / std seen.
2. Selection: ``--chains`` random chains of each structure rigid, R, P, RR, RP, PR, 300 noisy
   samples each, `select_structure` over the same six candidates: the confusion matrix.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from common import machine, save
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from kinexplore.identification import (  # noqa: E402
    DEFAULT_CANDIDATES,
    chain_model,
    display_name,
    identify,
    select_structure,
)
from kinexplore.identification.se2 import wrap_angle  # noqa: E402

from conftest import random_params, sample_chain  # noqa: E402


def calibration(structure: str, chains: int, runs: int, rng) -> dict:
    model = chain_model(structure)
    spread, ratio, worst = [], [], 0.0
    bar = tqdm(range(chains), desc=f"calibration {display_name(structure)}", leave=False,
               disable=None)
    for _ in bar:
        x = random_params(structure, rng)
        _, q = sample_chain(structure, x, 300, rng, noise=0.0)
        clean = model.predict(x, q)
        normalized, errors, stds = [], [], []
        for _ in range(runs):
            result = identify(clean + rng.normal(0.0, 1e-3, clean.shape), structure)
            err = result.x - x
            err[model.angle_params] = wrap_angle(err[model.angle_params])
            normalized.append(err / result.std)
            errors.append(err)
            stds.append(result.std)
        spread.append(np.std(normalized, axis=0))
        ratio.append(np.mean(stds, axis=0) / np.std(errors, axis=0))
        worst = max(worst, float(np.max(np.abs(normalized))))
    spread, ratio = np.array(spread), np.array(ratio)
    return {"structure": structure, "params": list(model.param_names),
            "spread_mean": spread.mean(axis=0).tolist(),
            "std_over_true_spread_min": ratio.min(axis=0).tolist(),
            "std_over_true_spread_max": ratio.max(axis=0).tolist(),
            "worst_abs_error_over_std": worst}


def confusion(chains: int, rng) -> dict:
    table = {s: {c: 0 for c in DEFAULT_CANDIDATES} for s in DEFAULT_CANDIDATES}
    for s in DEFAULT_CANDIDATES:
        bar = tqdm(range(chains), desc=f"selection {display_name(s)}", leave=False,
                   disable=None)
        for _ in bar:
            z, _ = sample_chain(s, random_params(s, rng), 300, rng, noise=1e-3)
            table[s][select_structure(z).structure] += 1
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=40)
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    cal = [calibration(s, max(args.chains // 4, 1), args.runs, rng) for s in ("", "R", "RR")]
    conf = confusion(args.chains, rng)
    lines = [f"Calibration: 300 samples, 1 mm / 1 mrad, {args.runs} noise draws per chain, "
             f"{max(args.chains // 4, 1)} random chains per structure"]
    for c in cal:
        lines.append(f"  {display_name(c['structure'])}: worst |error|/std "
                     f"{c['worst_abs_error_over_std']:.2f}")
        for k, name in enumerate(c["params"]):
            lines.append(f"    {name:<7} spread of error/std {c['spread_mean'][k]:.3f}; "
                         f"reported std / true spread {c['std_over_true_spread_min'][k]:.2f}"
                         f" .. {c['std_over_true_spread_max'][k]:.2f}")
    lines.append("")
    lines.append(f"Structure selection ({args.chains} random chains each, 300 samples, 1 mm / "
                 "1 mrad): rows truth, columns chosen")
    names = [display_name(s) for s in DEFAULT_CANDIDATES]
    lines.append("  " + f"{'':>6}" + "".join(f"{n:>7}" for n in names))
    correct = 0
    for s in DEFAULT_CANDIDATES:
        correct += conf[s][s]
        lines.append("  " + f"{display_name(s):>6}"
                     + "".join(f"{conf[s][c]:>7}" for c in DEFAULT_CANDIDATES))
    total = args.chains * len(DEFAULT_CANDIDATES)
    lines.append(f"  right: {correct} / {total}")
    save("calibration", {"machine": machine(), "calibration": cal,
                         "confusion": {display_name(k): {display_name(c): n for c, n in v.items()}
                                       for k, v in conf.items()},
                         "selection_right": correct, "selection_total": total},
         "\n".join(lines))


if __name__ == "__main__":
    main()
