"""Monte-Carlo efficiency of Method II: RMSE / sqrt(CRLB) per constant, and iteration counts.

Run: python benchmarks/bench_crlb.py [--runs 500] [--samples 100]

For Example 1 (scissors, R) and Example 2 (glasses, RR), one fixed trajectory of random joint
values is observed ``--runs`` times with fresh Gaussian noise (1 mm on x and y, 1 mrad on phi).
The RMSE of each constant over the runs (angles modulo 2 pi) is divided by the square root of
the Cramer-Rao bound for that trajectory and noise: 1.0 is an efficient estimator.  The same
runs are then started from the paper's initial guesses (Table I: (1, 1, 45, 120 deg); Table II:
(0.1, 0.4, 0.25, 10, 160 deg)) to count iterations of Levenberg-Marquardt and Gauss-Newton.
"""

from __future__ import annotations

import argparse

import numpy as np
from common import GLASSES, SCISSORS, machine, save
from tqdm import tqdm

from kinexplore.identification import chain_model, cramer_rao_bound, fit_method2, identify
from kinexplore.identification.se2 import wrap_angle

PAPER_GUESS = {
    "R": np.array([1.0, 1.0, np.radians(45), np.radians(120)]),
    "RR": np.array([0.1, 0.4, 0.25, np.radians(10), np.radians(160)]),
}
NOISE = (1e-3, 1e-3)  # m, rad


def study(structure: str, truth: np.ndarray, runs: int, samples: int, rng) -> dict:
    model = chain_model(structure)
    q = rng.uniform(-1.2, 1.2, (samples, model.p))
    clean = model.predict(truth, q)
    crlb = cramer_rao_bound(structure, truth, q, NOISE).std
    errors, iters = [], {"lm_blind": [], "lm_paper_guess": [], "gn_paper_guess": []}
    failures = {"lm_paper_guess": 0, "gn_paper_guess": 0}
    for _ in tqdm(range(runs), desc=f"{structure} Monte Carlo", leave=False, disable=None):
        z = clean + rng.normal(0.0, 1.0, clean.shape) * np.array([NOISE[0], NOISE[0], NOISE[1]])
        result = identify(z, structure, noise=NOISE)
        err = result.x - truth
        err[model.angle_params] = wrap_angle(err[model.angle_params])
        errors.append(err)
        iters["lm_blind"].append(result.iterations)
        for key, algorithm in (("lm_paper_guess", "lm"), ("gn_paper_guess", "gn")):
            fit = fit_method2(z, structure, x0=PAPER_GUESS[structure], noise=NOISE,
                              algorithm=algorithm, warn=False)
            ok = fit.converged and np.max(model.parameter_errors(fit.x, result.x)) < 1e-6
            if ok:
                iters[key].append(fit.iterations)
            else:
                failures[key] += 1
    errors = np.array(errors)
    rmse = np.sqrt(np.mean(errors**2, axis=0))
    return {
        "structure": structure, "runs": runs, "samples": samples,
        "params": list(model.param_names), "rmse": rmse.tolist(), "sqrt_crlb": crlb.tolist(),
        "ratio": (rmse / crlb).tolist(), "bias": errors.mean(axis=0).tolist(),
        "iterations_median": {k: float(np.median(v)) if v else None for k, v in iters.items()},
        "iterations_max": {k: int(np.max(v)) if v else None for k, v in iters.items()},
        "failures_from_paper_guess": failures,
    }


def format_study(s: dict) -> list[str]:
    lines = [f"{s['structure']}: {s['runs']} runs x {s['samples']} samples, noise 1 mm / 1 mrad",
             f"  {'constant':<8} {'RMSE':>12} {'sqrt(CRLB)':>12} {'ratio':>7}"]
    for name, r, c, ratio in zip(s["params"], s["rmse"], s["sqrt_crlb"], s["ratio"],
                                 strict=True):
        unit, scale = ("mrad", 1e3) if name.startswith("theta") else ("mm", 1e3)
        lines.append(f"  {name:<8} {r * scale:9.4f} {unit:<4}{c * scale:9.4f} {unit:<4}"
                     f"{ratio:7.3f}")
    med, mx, fail = s["iterations_median"], s["iterations_max"], s["failures_from_paper_guess"]
    lines.append(f"  iterations (median / max): blind LM {med['lm_blind']:.0f} / {mx['lm_blind']};"
                 f" LM from the paper's guess {med['lm_paper_guess']} / {mx['lm_paper_guess']}"
                 f" ({fail['lm_paper_guess']} failed); Gauss-Newton from the paper's guess "
                 f"{med['gn_paper_guess']} / {mx['gn_paper_guess']} "
                 f"({fail['gn_paper_guess']} failed)")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=500)
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    studies = [study("R", SCISSORS, args.runs, args.samples, rng),
               study("RR", GLASSES, args.runs, args.samples, rng)]
    lines = []
    for s in studies:
        lines += format_study(s) + [""]
    worst = max(max(s["ratio"]) for s in studies)
    lines.append(f"worst RMSE / sqrt(CRLB) over every constant: {worst:.3f}")
    save("crlb", {"machine": machine(), "studies": studies, "worst_ratio": worst},
         "\n".join(lines))


if __name__ == "__main__":
    main()
