"""The result object every estimator returns."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .chain import display_name
from .se2 import FloatArray


@dataclass
class IdentificationResult:
    """Estimate of a chain's constants, with its uncertainty and convergence history.

    Attributes
    ----------
    structure : joint types between the grasps (``""`` rigid, ``"R"``, ``"RP"``, ...).
    param_names : names of the constants, in the order of ``x``.
    x : canonical estimate (lengths >= 0 m, angles in (-pi, pi] rad).
    std : standard deviation of each constant (inf where the data cannot excite it).
    covariance : covariance of ``x``, reduced over the per-sample joint variables.
    joints : per-sample joint variables, shape (l, p) (rad for revolute, m for prismatic).
    iterations : solver iterations taken.
    converged : whether the stopping test was met (not merely the iteration limit).
    cost : half the sum of squared whitened residuals at the estimate.
    residual_rms : root-mean-square whitened residual per scalar equation (m; angles enter
        scaled by ``angle_scale`` m/rad unless a noise model whitened them).
    residual_rms_position : RMS position residual (m).
    residual_rms_angle : RMS angle residual (rad).
    sigma : noise scale estimated from the residuals (1.0 when a noise model was given).
    dof : degrees of freedom of the residual (equations minus unknowns).
    history : per-iteration records (``cost``, ``damping``, ``step``, ``x``).
    condition_number : of the column-scaled reduced information matrix.
    unexcited : constants the data do not determine (empty when all are identifiable).
    method : ``"II-lm"``, ``"II-gn"``, ``"I-batch"``, ``"I-online"``.
    message : why the solver stopped.
    """

    structure: str
    param_names: tuple[str, ...]
    x: FloatArray
    std: FloatArray
    covariance: FloatArray
    joints: FloatArray
    iterations: int
    converged: bool
    cost: float
    residual_rms: float
    residual_rms_position: float
    residual_rms_angle: float
    sigma: float
    dof: int
    n_samples: int
    condition_number: float
    unexcited: tuple[str, ...] = ()
    method: str = "II-lm"
    message: str = ""
    history: list[dict] = field(default_factory=list)

    @property
    def params(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.param_names, self.x, strict=True)}

    @property
    def std_dict(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.param_names, self.std, strict=True)}

    @property
    def identifiable(self) -> bool:
        return not self.unexcited

    def to_dict(self) -> dict:
        """JSON-ready summary (SI units; non-finite std written as null)."""

        def finite_or_none(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {
            "structure": self.structure,
            "params": self.params,
            "std": {n: finite_or_none(v) for n, v in self.std_dict.items()},
            "iterations": self.iterations,
            "converged": self.converged,
            "residual_rms": self.residual_rms,
            "residual_rms_position_m": self.residual_rms_position,
            "residual_rms_angle_rad": self.residual_rms_angle,
            "n_samples": self.n_samples,
            "condition_number": finite_or_none(self.condition_number),
            "unexcited": list(self.unexcited),
            "method": self.method,
        }

    def __repr__(self) -> str:
        parts = ", ".join(
            f"{n}={v:.4g}±{s:.2g}" for n, v, s in zip(self.param_names, self.x, self.std,
                                                    strict=True)
        )
        return (
            f"IdentificationResult({display_name(self.structure)}: {parts}; "
            f"iterations={self.iterations}, converged={self.converged}, "
            f"residual_rms={self.residual_rms:.3g})"
        )
