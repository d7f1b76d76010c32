"""What the whole package shares: the arm joints and their order, and the slots of the
constants vector in the observation.

Depends on nothing, so every layer (identification, envs, baselines, agents) may import it.
"""

from __future__ import annotations

JOINT_NAMES: tuple[str, ...] = ("arm1_q1", "arm1_q2", "arm2_q1", "arm2_q2")
"""The arm joints in the order of every per-joint vector (``joint_pos``, ``joint_vel``,
``joint_effort``, ``pas``, ``move``): arm 1's shoulder and elbow, then arm 2's."""

N_JOINTS = len(JOINT_NAMES)
"""Arm joints: two planar arms of two revolute joints each."""

PARAM_SLOTS: tuple[str, ...] = ("a0", "a1", "a2", "theta0", "theta1", "theta2", "theta3")
"""Slots of the observation's ``estimate`` and ``std`` vectors: every constant of the largest
chain structure (lengths in m, angles in rad); a structure without a constant leaves its slot
0."""

TEST_SEEDS_FROM = 1_000_000
"""First episode seed of the test split.  Seeds below it are development seeds: anything tuned,
selected or probed on them.  The test split is for final records only, each taken once and
saying which split it used (docs/benchmarks.md, "Seeds")."""

RECORD_EPISODES = 200
"""Seeds per agent and environment of a final record on the test split (the README's table,
``benchmarks/bench_limit.py``): enough for a 95 % interval of a few points on a rate near the
ends, and for claims that rest on at least 100 unseen seeds."""

__all__ = ["JOINT_NAMES", "N_JOINTS", "PARAM_SLOTS", "RECORD_EPISODES", "TEST_SEEDS_FROM"]
