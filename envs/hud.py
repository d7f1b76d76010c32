"""The frame's text: the block above the scene (step and time, partition, truth and belief,
worst std, error and load, with a load gauge) and the legend below it."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ..identification.chain import chain_model, display_name
from ..identification.scoring import parameter_errors
from .frame import (
    ARM,
    BACKGROUND,
    FOOTER,
    GAUGE,
    GHOST,
    HEADER,
    HEIGHT,
    LABEL_SIZE,
    LINE_HEIGHT,
    MUTED,
    PANEL,
    SAFE,
    TRACK,
    TRACK_WIDTH,
    WIDTH,
    Drawable,
    Pen,
    linkage_of,
    load_colour,
    world_of,
)

if TYPE_CHECKING:
    import pygame

    from ..identification.online import Posterior
    from .linkage import Linkage


class Hud(Pen):
    """Draws the text block and the legend."""

    def _header(self, surf: pygame.Surface, env: Drawable, load: float, ghost: bool) -> None:
        pg = self.pygame
        pg.draw.rect(surf, PANEL, (0, 0, WIDTH, HEADER))
        y = 8
        for text in status_lines(env, ghost):
            self._text(surf, text, (12, y))
            y += LINE_HEIGHT
        gx, gw, gh = WIDTH - GAUGE[0] - 20, *GAUGE  # the load gauge, right of the last line
        gy = y - LINE_HEIGHT + 1
        pg.draw.rect(surf, BACKGROUND, (gx, gy, gw, gh))
        pg.draw.rect(surf, load_colour(load), (gx, gy, int(gw * min(1.0, load)), gh))
        pg.draw.rect(surf, MUTED, (gx, gy, gw, gh), 1)

    def _legend(self, surf: pygame.Surface) -> None:
        pg = self.pygame
        top = HEIGHT - FOOTER
        pg.draw.rect(surf, PANEL, (0, top, WIDTH, FOOTER))
        y = top + FOOTER // 2
        x = 12
        items: list[tuple[str, Callable[[float], None]]] = [
            ("arm", lambda x: self._line(surf, ARM, (x, y), (x + 22, y), 6)),
            ("object (colour: load)", lambda x: self._line(surf, SAFE, (x, y), (x + 22, y), 6)),
            ("estimate (x: its grasp 2)",
             lambda x: self._dashed(surf, GHOST, [(x, y), (x + 24, y)], 3)),
            ("slide track and stops",
             lambda x: self._line(surf, TRACK, (x, y), (x + 22, y), TRACK_WIDTH // 2)),
            ("G grasp, J hidden joint", lambda x: None),
        ]
        for text, icon in items:
            icon(x)
            x += 30 + self._text(surf, text, (x + 30, y - LABEL_SIZE // 2 + 2), MUTED,
                                 small=True) + 16


def status_lines(env: Drawable, ghost: bool = True) -> list[str]:
    """The text block: step and time, partition, truth and belief, worst std, error and load.

    ``ghost`` says whether the estimate's ghost could be drawn (its joints fitted).
    """
    world, truth, belief = world_of(env), linkage_of(env), env.identifier.posterior
    step = int(round(world.time / world.config.control_period))
    pas = partition_of(env)
    lines = [f"step {step}  ({world.time:.2f} s)     partition (PAS): arm 1 {pas[0]} {pas[1]},"
             f" arm 2 {pas[2]} {pas[3]}   (1 = servoed, joint drawn filled)"]
    name = f" ({truth.name})" if truth.name else ""
    if belief.structure is None:
        lines.append(f"truth: {display_name(truth.structure)}{name}     belief: none yet")
        lines.append("")
    else:
        prob = float(belief.probabilities.get(belief.structure, 0.0))
        lines.append(f"truth: {display_name(truth.structure)}{name}     belief: "
                     f"{display_name(belief.structure)}, p = {prob:.2f}"
                     + ("" if ghost else "   (no ghost: the joints could not be fitted)"))
        error = _estimate_error(truth, belief)
        lines.append(f"worst std: {_mm_deg(*_split(belief.std))}     error vs truth: "
                     + (_mm_deg(*error) if error else "wrong structure"))
    load, force, torque = load_of(env)
    lines.append(f"load: {load:4.0%}     force {force:6.1f} N of {env.damage_force:.0f}     "
                 f"torque {torque:5.2f} N m of {env.damage_torque:.0f}")
    return lines


def partition_of(env: Drawable) -> np.ndarray:
    """The partition in force (4,) int, 1 = primary: the one the last step was taken with."""
    return np.asarray(env.partition, dtype=int)


def load_of(env: Drawable) -> tuple[float, float, float]:
    """Load (fraction of the damage threshold), force (N) and torque (N m) of the last step."""
    force, torque = world_of(env).interaction()
    return max(force / env.damage_force, torque / env.damage_torque), force, torque


def _split(values: dict[str, float]) -> tuple[list[float], list[float]]:
    lengths = [abs(v) for n, v in values.items() if not n.startswith("theta")]
    angles = [abs(v) for n, v in values.items() if n.startswith("theta")]
    return lengths, angles


def _mm_deg(lengths: Sequence[float], angles: Sequence[float]) -> str:
    """The largest length (mm) and angle (deg); ``unbounded`` for an infinite one."""
    parts = []
    for values, scale, unit in ((lengths, 1e3, "mm"), (angles, 180 / math.pi, "deg")):
        if len(values):
            worst = max(values)
            parts.append(f"{worst * scale:.3g} {unit}" if math.isfinite(worst)
                         else f"unbounded ({unit})")
    return " / ".join(parts) or "-"


def _estimate_error(truth: Linkage,
                    belief: Posterior) -> tuple[list[float], list[float]] | None:
    """Per-constant errors (m, rad) split into lengths and angles; None for a wrong structure."""
    if belief.structure != truth.structure:
        return None
    model = chain_model(truth.structure)
    x = np.array([belief.estimate[n] for n in model.param_names], dtype=float)
    err = parameter_errors(truth.structure, x, truth.x)
    return _split(dict(zip(model.param_names, err, strict=True)))
