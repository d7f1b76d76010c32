"""The frame a renderer draws: its layout (pixels) and colours, what it is drawn from
(:class:`Drawable`), and the pygame drawing primitives that the scene and the text block share.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
from gymnasium.error import DependencyNotInstalled

if TYPE_CHECKING:  # pygame itself is imported when a Renderer is made (the render extra)
    import pygame

    from ..identification.kinematics import DualArmRobot
    from ..identification.online import OnlineIdentifier
    from .linkage import Linkage
    from .world import World


WIDTH, HEIGHT = 768, 576
"""Frame size (pixels): 4:3, both multiples of 16 (the macroblock video encoders work in)."""

HEADER = 104
"""Height (pixels) of the text block above the scene."""

FOOTER = 26
"""Height (pixels) of the legend strip below the scene."""

PAD = 14
"""Blank border (pixels) around the scene."""

FONT_SIZE, LABEL_SIZE = 22, 18
"""Font sizes (pixels) of the text block and of labels."""

LINE_HEIGHT = 23
"""Distance (pixels) between two lines of the text block."""

GAUGE = (170, 14)
"""Width and height (pixels) of the load gauge."""

TRACK_WIDTH = 15
"""Width (pixels) of a sliding joint's track, drawn under the object."""

DASH, GAP = 9, 6
"""Dash and gap lengths (pixels) of the ghost's dashed lines."""

# Colours (RGB).
BACKGROUND = (250, 250, 250)
PANEL = (236, 239, 244)
INK = (30, 30, 30)
MUTED = (110, 110, 120)
ARM = (60, 90, 160)
RAIL = (90, 90, 90)
TRACK = (205, 205, 210)
GRASP = (20, 20, 20)
GHOST = (170, 40, 200)
SAFE, WARN, DAMAGE = (40, 150, 60), (230, 150, 20), (215, 35, 35)
"""Load colours: unloaded, half the damage threshold, at the threshold."""

Colour = tuple[int, int, int]
"""An RGB colour."""

Point = Sequence[float] | np.ndarray
"""A 2-vector: a world point (m, y up) or a pixel (y down)."""

Box = tuple[float, float, float, float]
"""A pixel box (left, top, width, height)."""

Label = tuple[str, Point, np.ndarray, bool]
"""A label to place: (text, pixel point, hint direction, fixed along the hint)."""


class Drawable(Protocol):
    """What a frame is drawn from: the environment's robot, its world and hidden linkage (None
    before the first reset), its identifier, the partition in force and the damage thresholds
    (N, N m).  :class:`~kinexplore.envs.linkage_env.LinkageEnv` is one."""

    @property
    def robot(self) -> DualArmRobot: ...
    @property
    def world(self) -> World | None: ...
    @property
    def linkage(self) -> Linkage | None: ...
    @property
    def identifier(self) -> OnlineIdentifier: ...
    @property
    def partition(self) -> np.ndarray: ...
    @property
    def damage_force(self) -> float: ...
    @property
    def damage_torque(self) -> float: ...


def world_of(source: Drawable) -> World:
    """The world ``source`` shows; RuntimeError before the first reset."""
    if source.world is None:
        raise RuntimeError("call reset() before render()")
    return source.world


def linkage_of(source: Drawable) -> Linkage:
    """The hidden linkage ``source`` shows; RuntimeError before the first reset."""
    if source.linkage is None:
        raise RuntimeError("call reset() before render()")
    return source.linkage


def load_colour(load: float) -> Colour:
    """Green at no load, amber at half the damage threshold, red at (and beyond) it."""
    t = min(1.0, max(0.0, float(load)))
    a, b, u = (SAFE, WARN, 2 * t) if t < 0.5 else (WARN, DAMAGE, 2 * t - 1)
    r, g, b_ = (int(round(x + (y - x) * u)) for x, y in zip(a, b, strict=True))
    return r, g, b_



class Pen:
    """pygame's drawing primitives on a surface, anti-aliased, and text in the frame's fonts
    (set once a display is set up); making one loads pygame (the render extra)."""

    def __init__(self) -> None:
        try:
            import pygame
            import pygame.gfxdraw
        except ImportError as err:
            raise DependencyNotInstalled(
                "pygame is not installed; install the render extra: "
                'pip install "kinexplore[render]"'
            ) from err
        self.pygame, self.gfx = pygame, pygame.gfxdraw
        self.fonts: tuple[pygame.font.Font, pygame.font.Font] | None = None  # text, labels

    def _line(self, surf: pygame.Surface, colour: Colour, a: Point, b: Point, width: int) -> None:
        """A straight line of ``width`` pixels with round ends, anti-aliased."""
        (ax, ay), (bx, by) = a, b
        if width <= 1:
            self.pygame.draw.aaline(surf, colour, (ax, ay), (bx, by))
            return
        dx, dy = bx - ax, by - ay
        n = math.hypot(dx, dy)
        if n > 1e-9:
            ox, oy = -dy / n * width / 2, dx / n * width / 2
            poly = [(ax + ox, ay + oy), (bx + ox, by + oy), (bx - ox, by - oy), (ax - ox, ay - oy)]
            self.gfx.filled_polygon(surf, poly, colour)
            self.gfx.aapolygon(surf, poly, colour)
        for x, y in (a, b):
            self._disc(surf, (x, y), width / 2, colour)

    def _disc(self, surf: pygame.Surface, c: Point, r: float, fill: Colour,
              outline: Colour | None = None) -> None:
        x, y, r = int(round(c[0])), int(round(c[1])), max(1, int(round(r)))
        self.gfx.filled_circle(surf, x, y, r, fill)
        self.gfx.aacircle(surf, x, y, r, outline or fill)
        if outline is not None:
            self.gfx.aacircle(surf, x, y, r - 1, outline)

    def _ring(self, surf: pygame.Surface, c: Point, r: float, colour: Colour) -> None:
        """An unfilled circle two pixels wide."""
        x, y, r = int(round(c[0])), int(round(c[1])), max(2, int(round(r)))
        self.gfx.aacircle(surf, x, y, r, colour)
        self.gfx.aacircle(surf, x, y, r - 1, colour)

    def _dashed(self, surf: pygame.Surface, colour: Colour, points: Sequence[Point],
                width: int) -> None:
        """A dashed polyline; the dash pattern runs on across its corners."""
        phase = 0.0  # distance (pixels) into the current dash + gap period
        for a, b in zip(points[:-1], points[1:], strict=True):
            a, b = np.asarray(a, float), np.asarray(b, float)
            length = float(np.hypot(*(b - a)))
            s = 0.0
            while s < length:
                in_dash = phase < DASH
                step = min((DASH - phase) if in_dash else (DASH + GAP - phase), length - s)
                if in_dash:
                    u0, u1 = s / length, (s + step) / length
                    self._line(surf, colour, a + u0 * (b - a), a + u1 * (b - a), width)
                s += step
                phase = (phase + step) % (DASH + GAP)

    def _text(self, surf: pygame.Surface, text: str, pos: Point, colour: Colour = INK,
              small: bool = False, boxed: bool = False) -> int:
        """Blit ``text`` with its top left at ``pos``; returns its width (pixels)."""
        if self.fonts is None:
            return 0
        img = self.fonts[1 if small else 0].render(text, True, colour)
        if boxed:  # a light box keeps labels readable over lines
            box = img.get_rect(topleft=(int(pos[0]), int(pos[1]))).inflate(4, 2)
            self.pygame.draw.rect(surf, BACKGROUND, box)
        surf.blit(img, (int(pos[0]), int(pos[1])))
        return img.get_width()

