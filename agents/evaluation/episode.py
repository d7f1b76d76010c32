"""The record of one scored episode."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass
class Episode:
    """The scores of one episode (SI units; errors are absolute, angles modulo 2 pi).

    ``identified_step`` is the step of the confident identification (None if there was none);
    ``success`` and ``false_identification`` judge it.  ``found_structure`` and the errors are
    those of the identifier's posterior at that step, or at the episode's end.
    ``param_std`` are the standard deviations that posterior reported.
    ``steps_to_tolerance`` is the first step at which that posterior was right and within
    tolerance, whether or not it was confident yet (an oracle's view, for analysis).
    ``shielded`` says whether the agent played behind the safety shield.
    """

    env: str
    agent: str
    seed: int
    true_structure: str
    found_structure: str | None
    structure_probability: float
    true_mobility: int
    found_mobility: int | None
    identified_step: int | None
    success: bool
    false_identification: bool
    damaged: bool
    param_errors: dict[str, float]
    param_std: dict[str, float]
    worst_length_error: float | None
    worst_angle_error: float | None
    steps: int
    budget: int
    steps_to_tolerance: int | None
    peak_force: float
    peak_torque: float
    peak_drift: float  # m: the largest closure error of the simulated chain (physics health)
    physics_failure: str
    wall_time: float
    shielded: bool = False
    privileged: bool = False  # a privileged agent (the oracle) read the hidden object
    error_trace: list[float] = field(default_factory=list)
    force_trace: list[float] = field(default_factory=list)

    def public(self) -> dict[str, Any]:
        """The JSON record (without the traces)."""
        d = asdict(self)
        d.pop("error_trace")
        d.pop("force_trace")
        return d

    @property
    def steps_to_success(self) -> int:
        """Steps to a successful identification; the budget for a failed episode."""
        if self.success and self.identified_step is not None:
            return self.identified_step
        return self.budget
