"""Method II solve time, time per iteration and peak memory against l, and against scipy.

Run: python benchmarks/bench_method2_scaling.py [--max-scipy 50000]

* ours: Levenberg-Marquardt with per-sample elimination (identify, structure RR);
* scipy: least_squares(method="trf", jac_sparsity=..., x_scale="jac") on the same residuals,
  same starting point (the same blind guess), unknowns x and every sample's joints;
* the whole `kinexplore identify DATA.csv --structure RR --json` command (process start,
  import, CSV reading, fit, output) on 50,000 samples, against the same whole job done with
  scipy (this file run as `--scipy-job DATA.csv`: process start, imports, CSV reading, blind
  guess, sparsity pattern, TRF solve) and against scipy's solve alone.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from common import GLASSES, glasses_samples, machine, save
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from kinexplore.identification import chain_model, identify
from kinexplore.identification.initial import blind_guess, initial_joints
from kinexplore.identification.method2 import pose_residuals


def ours(z):
    tracemalloc.start()
    t0 = time.perf_counter()
    result = identify(z, "RR")
    elapsed = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return result, elapsed, peak


def scipy_trf(z):
    model = chain_model("RR")
    n = z.shape[0]
    x0 = blind_guess(model, z)
    q0 = initial_joints(model, x0, z)
    k = model.n_params

    def fun(theta):
        return pose_residuals(model, theta[:k], theta[k:].reshape(n, 2), z).ravel()

    sparsity = lil_matrix((3 * n, k + 2 * n), dtype=int)
    sparsity[:, :k] = 1
    for m in range(3):
        rows = 3 * np.arange(n) + m
        sparsity[rows, k + 2 * np.arange(n)] = 1
        sparsity[rows, k + 2 * np.arange(n) + 1] = 1
    tracemalloc.start()
    t0 = time.perf_counter()
    sol = least_squares(fun, np.concatenate([x0, q0.ravel()]), method="trf",
                        jac_sparsity=sparsity.tocsr(), x_scale="jac")
    elapsed = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return sol, elapsed, peak


def timed(argv: list[str], env: dict[str, str] | None = None) -> float:
    """Wall time of the process ``argv`` (in environment ``env``, by default this one's)."""
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def whole_jobs(z, repeats: int = 3) -> tuple[float, float]:
    """Best-of-``repeats`` wall time of our command and of the scipy job, same CSV."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rr.csv"
        np.savetxt(path, z, delimiter=",", header="x,y,phi", comments="")
        ours_cmd = [sys.executable, "-m", "kinexplore.cli", "identify", str(path),
                    "--structure", "RR", "--json"]
        scipy_cmd = [sys.executable, __file__, "--scipy-job", str(path)]
        return (min(timed(ours_cmd) for _ in range(repeats)),
                min(timed(scipy_cmd) for _ in range(repeats)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--max-scipy", type=int, default=50_000)
    parser.add_argument("--scipy-job", metavar="CSV", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.scipy_job:
        sol, _, _ = scipy_trf(np.loadtxt(args.scipy_job, delimiter=",", skiprows=1))
        print(sol.x[:5])
        return
    rng = np.random.default_rng(0)
    model = chain_model("RR")
    rows = []
    lines = ["Method II (RR, sigma = 1 mm / 1 mrad): ours vs scipy least_squares TRF "
             "+ jac_sparsity",
             f"{'l':>8} {'ours s':>9} {'iters':>6} {'ms/iter':>8} {'us/iter/sample':>15} "
             f"{'peak MB':>8} | {'scipy s':>9} {'nfev':>5} {'peak MB':>8} {'speed-up':>8} "
             f"{'max |dx| ours-scipy':>19}"]
    for n in (100, 1_000, 10_000, 50_000, 100_000, 1_000_000):
        z, _ = glasses_samples(n, rng)
        result, t_ours, peak_ours = ours(z)
        iters = max(result.iterations, 1)
        row = {"l": n, "ours_s": t_ours, "iterations": result.iterations,
               "ms_per_iteration": 1e3 * t_ours / iters,
               "us_per_iteration_per_sample": 1e6 * t_ours / iters / n,
               "ours_peak_mb": peak_ours / 2**20, "converged": result.converged,
               "max_err_vs_truth": float(np.max(model.parameter_errors(result.x, GLASSES)))}
        text = (f"{n:>8} {t_ours:9.3f} {result.iterations:>6} {row['ms_per_iteration']:8.2f} "
                f"{row['us_per_iteration_per_sample']:15.3f} {row['ours_peak_mb']:8.1f} | ")
        if n <= args.max_scipy:
            sol, t_sp, peak_sp = scipy_trf(z)
            x_sp = model.canonical(sol.x[: model.n_params])[0]
            diff = float(np.max(model.parameter_errors(x_sp, result.x)))
            row.update({"scipy_s": t_sp, "scipy_nfev": int(sol.nfev),
                        "scipy_peak_mb": peak_sp / 2**20, "speedup": t_sp / t_ours,
                        "max_param_diff": diff})
            text += (f"{t_sp:9.3f} {sol.nfev:>5} {peak_sp / 2**20:8.1f} {t_sp / t_ours:8.1f} "
                     f"{diff:19.2e}")
        else:
            text += f"{'(not run)':>9}"
        rows.append(row)
        lines.append(text)
        print(text, flush=True)
    z, _ = glasses_samples(50_000, rng)
    t_cmd, t_job = whole_jobs(z)
    t_sp = min(scipy_trf(z)[1] for _ in range(3))
    t_fit = min(ours(z)[1] for _ in range(3))
    lines.append("")
    lines.append("50,000 RR samples, best of 3 each:")
    lines.append(f"  whole `kinexplore identify` command {t_cmd:.2f} s vs the whole scipy job "
                 f"{t_job:.2f} s: {t_job / t_cmd:.1f}x")
    lines.append(f"  our solve {t_fit:.3f} s vs scipy's TRF solve {t_sp:.3f} s: "
                 f"{t_sp / t_fit:.1f}x")
    lines.append(f"  whole command vs scipy's solve alone: {t_sp / t_cmd:.1f}x")
    per_sample = [r["us_per_iteration_per_sample"] for r in rows if r["l"] >= 10_000]
    lines.append(f"time per iteration per sample for l >= 10^4: {min(per_sample):.2f} .. "
                 f"{max(per_sample):.2f} us (linear in l when this stays flat)")
    save("method2_scaling", {"machine": machine(), "rows": rows,
                             "command_50k_s": t_cmd, "scipy_job_50k_s": t_job,
                             "scipy_solve_50k_s": t_sp, "our_solve_50k_s": t_fit,
                             "command_vs_scipy_job": t_job / t_cmd,
                             "solve_vs_solve": t_sp / t_fit,
                             "command_vs_scipy_solve": t_sp / t_cmd}, "\n".join(lines))


if __name__ == "__main__":
    main()
