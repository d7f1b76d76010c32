"""Helpers shared by the benchmark scripts (not installed)."""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"

GLASSES = np.array([0.2, 0.3, 0.2, 0.0, np.pi])
SCISSORS = np.array([0.25, 0.25, 0.0, np.pi])


def glasses_samples(n: int, rng: np.random.Generator, noise: float = 1e-3):
    """Poses of Example 2's glasses moved through random joint values, with noise."""
    from kinexplore.identification import chain_model

    q = rng.uniform(-1.2, 1.2, (n, 2))
    z = chain_model("RR").predict(GLASSES, q)
    return z + rng.normal(0.0, noise, z.shape), q


def machine() -> dict:
    import scipy

    return {"python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "machine": platform.machine(),
            "cpus": __import__("os").cpu_count()}


def save(name: str, payload: dict, text: str) -> None:
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(payload, indent=2) + "\n")
    (RESULTS / f"{name}.txt").write_text(text + "\n")
    print(text)
