"""The recorded test-split episodes of the ids whose episodes did not change replay as recorded:
a sample of every frictionless id's final records (benchmarks/results/limit/<env>/base.json),
played again by the same agents on the same seeds, gives the same outcome, steps, structures
and errors.  The belief follows the summation order of the machine's BLAS and of the
identifier's compiled kernels in its last bits, so floats agree to 1e-9 (relative, or absolute
in their own units: m, rad, N, probability) rather than exactly."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from kinexplore.agents.evaluation.harness import run_episode
from kinexplore.agents.names import agent_factory

RECORDS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "limit"
FRICTIONLESS = ("Scissors-v0", "Glasses-v0", "Linkage-v0", "LinkageFragile-v0",
                "LinkageOOD-v0")
AGENTS = ("random+shield", "info-seeking", "paper-pipeline")
"""Cheap scripted agents of the ``base`` part; info-seeking is the one whose behaviour now reads
the public prior (it presses only where joints may stick)."""
PER_AGENT = 2
"""Recorded episodes replayed per agent and id (the first seeds of the record)."""
EXACT = ("success", "false_identification", "damaged", "steps", "identified_step",
         "found_structure", "true_structure", "steps_to_tolerance", "physics_failure")
FLOAT_AGREEMENT = 1e-9
"""How closely the replayed floats agree with the record (see the module docstring)."""
CLOSE = ("structure_probability", "worst_length_error", "worst_angle_error", "peak_force")


def recorded(env: str) -> list[dict]:
    episodes = json.loads((RECORDS / env / "base.json").read_text())["episodes"]
    picked: list[dict] = []
    for agent in AGENTS:
        picked += [e for e in episodes if e["agent"] == agent][:PER_AGENT]
    return picked


CASES = [(env, e) for env in FRICTIONLESS for e in recorded(env)]


@pytest.mark.parametrize("env, record", CASES,
                         ids=[f"{env}-{r['agent']}-{r['seed']}" for env, r in CASES])
def test_a_recorded_episode_replays(env, record):
    _, factory = agent_factory(record["agent"])
    episode = run_episode(factory, record["agent"], record["env"], record["seed"])
    for key in EXACT:
        assert getattr(episode, key) == record[key], key
    for key in CLOSE:
        mine, theirs = getattr(episode, key), record[key]
        assert (mine is None) == (theirs is None), key
        if mine is not None:
            assert math.isclose(mine, theirs, rel_tol=FLOAT_AGREEMENT,
                                abs_tol=FLOAT_AGREEMENT), key
