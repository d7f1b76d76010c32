"""Structure selection: fit every candidate chain and choose by the Bayesian information criterion.

Each sample's joint variables are unknowns too, so a structure with p joints spends k + p*l
parameters on l samples.  With an unknown noise scale,

    BIC = N ln(SSR / N) + (k + p l) ln N,     N = 3 l equations,

and with a known noise model BIC = chi^2 + (k + p l) ln N.  An extra joint that the data do not
need lowers the residual by about one noise variance per sample, far less than its penalty of
ln N per sample, so superfluous joints lose.  Posterior probabilities use equal priors.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .chain import DEFAULT_CANDIDATES, chain_model, display_name, parse_structure
from .noise import NoiseModel
from .result import IdentificationResult
from .uncertainty import IdentifiabilityWarning
from .validation import IdentificationError, check_samples


@dataclass
class SelectionResult:
    """The chosen structure, its fit, and the evidence for every candidate."""

    structure: str
    best: IdentificationResult
    results: dict[str, IdentificationResult]
    bic: dict[str, float]
    probabilities: dict[str, float]
    skipped: dict[str, str] = field(default_factory=dict)

    def table(self) -> list[dict]:
        rows = []
        for s in self.bic:
            r = self.results[s]
            rows.append({"structure": s, "bic": self.bic[s], "probability": self.probabilities[s],
                         "residual_rms": r.residual_rms, "converged": r.converged})
        return sorted(rows, key=lambda row: row["bic"])


def information_criterion(result: IdentificationResult, noise: NoiseModel | None) -> float:
    model = chain_model(result.structure)
    n_eq = 3 * result.n_samples
    n_free = model.n_params + model.p * result.n_samples
    ssr = 2.0 * result.cost
    if noise is None:
        fit = n_eq * np.log(max(ssr, np.finfo(float).tiny) / n_eq)
    else:
        fit = ssr
    return float(fit + n_free * np.log(n_eq))


def select_structure(
    z: ArrayLike,
    candidates: tuple[str, ...] | list[str] = DEFAULT_CANDIDATES,
    *,
    noise: NoiseModel | tuple[float, float] | float | None = None,
    max_length: float = 10.0,
    max_iter: int = 60,
    fit: Callable[..., IdentificationResult] | None = None,
    **fit_options: object,
) -> SelectionResult:
    """Fit each candidate structure to z and pick the one with the lowest BIC.

    ``fit`` is the per-structure estimator (default :func:`kinexplore.identification.identify`).
    Candidates with too few samples, or whose fit runs a length past ``max_length`` (m), are
    skipped and listed in ``skipped``: a revolute joint whose radius grows without bound is the
    limit of a slide, and no object two arms hold has links that long.
    """
    from .api import identify

    estimator: Callable[..., IdentificationResult] = fit or identify
    z = check_samples(z)
    noise = NoiseModel.parse(noise)
    names = [parse_structure(c) for c in candidates]
    if not names:
        raise ValueError("no candidate structures given")
    results: dict[str, IdentificationResult] = {}
    skipped: dict[str, str] = {}
    for s in names:
        try:
            with warnings.catch_warnings():
                # Over-complex candidates are routinely ill-conditioned; that is their evidence.
                warnings.simplefilter("ignore", IdentifiabilityWarning)
                result = estimator(z, s, noise=noise, max_iter=max_iter, **fit_options)
        except IdentificationError as err:
            skipped[s] = str(err)
            continue
        lengths = {n: v for n, v in result.params.items() if n.startswith("a")}
        too_long = {n: v for n, v in lengths.items() if abs(v) > max_length}
        if too_long:
            skipped[s] = (f"fitted {', '.join(f'{n} = {v:.3g} m' for n, v in too_long.items())}"
                          f" exceeds max_length = {max_length:g} m")
            continue
        results[s] = result
    if not results:
        raise IdentificationError(
            "no candidate structure can be fitted: " + "; ".join(skipped.values())
        )
    bic = {s: information_criterion(r, noise) for s, r in results.items()}
    best_bic = min(bic.values())
    weights = {s: np.exp(-0.5 * (b - best_bic)) for s, b in bic.items()}
    total = sum(weights.values())
    probabilities = {s: float(w / total) for s, w in weights.items()}
    structure = min(bic, key=lambda s: bic[s])
    return SelectionResult(structure, results[structure], results, bic, probabilities, skipped)


def describe(selection: SelectionResult) -> str:
    lines = [f"{'structure':>9}  {'BIC':>12}  {'probability':>11}  {'residual rms':>12}"]
    for row in selection.table():
        lines.append(f"{display_name(row['structure']):>9}  {row['bic']:12.1f}  "
                     f"{row['probability']:11.3g}  {row['residual_rms']:12.3g}")
    return "\n".join(lines)
