"""pygame rendering: a frame that explains the scene and the back end's belief.

A frame shows, scaled to fill the picture:

- the two arms, their joints filled when primary (servoed, in the PAS) and hollow when
  secondary (free), their bases as ground marks;
- the true object, coloured by its load (green unloaded, red at the damage threshold), with
  its hidden joints marked and labelled (``J1 R``, ``J2 P``): a sliding joint is drawn with its
  track (fixed to the link before it), the stops at both ends of its travel and the slider's
  carriage;
- the two grasp frames (``G1`` on arm 1, ``G2`` on arm 2) with their x-axes;
- the back end's estimate as a dashed ghost in a colour of its own, its joints fitted to the
  current pose and the chain hung from arm 1's grasp, so that where it misses grasp 2 the
  estimate is off;
- a text block: step and time, the partition, the true object, the belief's top structure and
  its probability, the worst standard deviation, the estimate's error and the load against the
  damage thresholds, with a load gauge;
- a one-line legend.

When the object is small in the scene, a close-up of it (labelled, with its magnification) is
drawn where it hides the least of the scene, and a frame in the scene shows where it looks.

The view is fitted to the scene when an episode starts, with room for the motion to come; it
widens (never narrows) within an episode if the scene leaves it, so that a video's camera stays
still.  The frame may show the truth: it is the environment's own picture, not an agent's input.

The renderer reads all it shows through :class:`~kinexplore.envs.frame.Drawable`; the scene's
geometry is :mod:`kinexplore.envs.scene`'s, the text block and the legend
:mod:`kinexplore.envs.hud`'s.  pygame is imported lazily (the ``render`` extra); only
``pygame.display`` (human mode) and ``pygame.font`` are initialized.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..identification.se2 import FloatArray
from .frame import (
    ARM,
    BACKGROUND,
    FONT_SIZE,
    FOOTER,
    GHOST,
    GRASP,
    HEADER,
    HEIGHT,
    INK,
    LABEL_SIZE,
    MUTED,
    PAD,
    PANEL,
    RAIL,
    TRACK,
    TRACK_WIDTH,
    WIDTH,
    Box,
    Colour,
    Drawable,
    Label,
    Point,
    load_colour,
    world_of,
)
from .hud import Hud, load_of, partition_of
from .scene import GhostGeometry, PivotMark, SlideMark, TruthGeometry, ghost_of, truth_geometry

if TYPE_CHECKING:  # pygame itself is imported when a Renderer is made (the render extra)
    import pygame

    from .world import World


VIEW_MARGIN = 0.12
"""Room (m) left around the scene at an episode's start, for the motion to come."""

INSET = (340, 216)
"""Size (pixels) of the object's close-up."""

INSET_MARGIN = (0.03, 0.15)
"""Room around the object in its close-up: at least 0.03 m, or 15 % of its size."""

INSET_MIN_ZOOM = 1.5
"""The close-up is drawn only if it magnifies at least this much; else the scene is labelled."""

LABEL_GAP = 16
"""Distance (pixels) of a label's centre from what it names."""

SEGMENT_SAMPLES = 12
"""Points per segment when testing where the close-up would hide the scene."""

ARM_WIDTH, OBJECT_WIDTH, GHOST_WIDTH, RAIL_WIDTH = 10, 9, 3, 2
"""Line widths (pixels)."""

JOINT_RADIUS, MARK_RADIUS = 6, 5
"""Radii (pixels) of arm-joint and hidden-joint markers."""

GRASP_SIZE = 9
"""Half-side (pixels) of a grasp frame's square marker; its x-axis tick is twice as long."""

CARRIAGE = (11, 7)
"""Half-length and half-width (pixels) of a sliding joint's carriage."""


class View:
    """World (m, y up) to pixel (y down) mapping with equal scales: the world box ``low`` to
    ``high`` fitted and centred in the pixel box ``(left, top, width, height)``."""

    def __init__(self, low: ArrayLike, high: ArrayLike, box: Box) -> None:
        self.low, self.high, self.box = np.asarray(low, float), np.asarray(high, float), box
        left, top, width, height = box
        span = np.maximum(self.high - self.low, 1e-6)  # a micrometre floor: never divide by 0
        self.scale = min(width / span[0], height / span[1])  # pixels per metre
        centre = (self.low + self.high) / 2
        self.origin = (left + width / 2 - self.scale * centre[0],
                       top + height / 2 + self.scale * centre[1])

    @classmethod
    def around(cls, points: np.ndarray, margin: float, box: Box) -> View:
        """The view of ``points`` with ``margin`` (m) on every side."""
        return cls(points.min(axis=0) - margin, points.max(axis=0) + margin, box)

    def contains(self, points: np.ndarray) -> bool:
        return bool(np.all(points >= self.low) and np.all(points <= self.high))

    def widened(self, points: np.ndarray, margin: float) -> View:
        """This view if it holds ``points``, else one holding both, with ``margin`` (m)."""
        if self.contains(points):
            return self
        return View.around(np.vstack([points, self.low, self.high]), margin, self.box)

    def px(self, p: Point) -> tuple[float, float]:
        """The pixel of world point ``p``."""
        return (self.origin[0] + self.scale * float(p[0]),
                self.origin[1] - self.scale * float(p[1]))

    def world(self, pixel: Point) -> FloatArray:
        """The world point at ``pixel`` (the inverse of :meth:`px`)."""
        return np.array([(pixel[0] - self.origin[0]) / self.scale,
                         (self.origin[1] - pixel[1]) / self.scale])


def _inset_boxes() -> list[tuple[int, int, int, int]]:
    """Candidate places (left, top, width, height) of the object's close-up, in preference
    order: bottom centre (between the arm bases), then the bottom and top corners."""
    w, h = INSET
    top, bottom = HEADER + PAD, HEIGHT - FOOTER - PAD - h
    left, centre, right = PAD, (WIDTH - w) // 2, WIDTH - PAD - w
    return [(centre, bottom, w, h), (left, bottom, w, h), (right, bottom, w, h),
            (left, top, w, h), (right, top, w, h), (centre, top, w, h)]


class Renderer(Hud):
    """Draws a :class:`~kinexplore.envs.frame.Drawable`, such as a
    :class:`~kinexplore.envs.linkage_env.LinkageEnv` (``draw(env)``)."""

    def __init__(self, mode: str, fps: int) -> None:
        super().__init__()
        self.mode, self.fps = mode, fps
        self.screen: pygame.Surface | None = None  # the window (human mode), at the first draw
        self.clock: pygame.time.Clock | None = None
        self.view: View | None = None  # the whole scene's View, fitted at an episode's first frame
        self.zoom: View | None = None  # the object's close-up View
        self.inset_box: tuple[int, int, int, int] = _inset_boxes()[0]
        self.show_inset = False
        self._world: World | None = None  # the world the views were fitted to (new: new episode)

    # -- frame ----------------------------------------------------------------------------------

    def _setup(self) -> None:
        pg = self.pygame
        if self.mode == "human":
            pg.display.init()
            self.screen = pg.display.set_mode((WIDTH, HEIGHT))
            pg.display.set_caption("kinexplore")
        self.clock = pg.time.Clock()
        try:
            pg.font.init()
            self.fonts = (pg.font.Font(None, FONT_SIZE), pg.font.Font(None, LABEL_SIZE))
        except (ImportError, NotImplementedError, RuntimeError):  # pygame without its font module
            self.fonts = None

    def _fit(self, env: Drawable, truth: TruthGeometry) -> tuple[View, View]:
        """Fit the views at an episode's start; afterwards only widen them.  Returns the scene's
        view and the close-up's."""
        scene = np.vstack([truth["points"], env.robot.bases[:, :2]])
        obj = truth["object_points"]
        size = float(np.max(obj.max(axis=0) - obj.min(axis=0)))
        margin = max(INSET_MARGIN[0], INSET_MARGIN[1] * size)
        if env.world is not self._world or self.view is None or self.zoom is None:
            self._world = env.world
            self.view = View.around(scene, VIEW_MARGIN, (PAD, HEADER + PAD, WIDTH - 2 * PAD,
                                                         HEIGHT - HEADER - FOOTER - 2 * PAD))
            self.inset_box = self._place_inset(self.view, truth)
            w, h = self.inset_box[2:]
            self.zoom = View.around(obj, margin, (PAD // 2, PAD // 2 + LABEL_SIZE,
                                                  w - PAD, h - PAD - LABEL_SIZE))
            self.show_inset = self.zoom.scale >= INSET_MIN_ZOOM * self.view.scale
        else:
            self.view = self.view.widened(scene, VIEW_MARGIN / 2)
            self.zoom = self.zoom.widened(obj, margin / 2)
        return self.view, self.zoom

    @staticmethod
    def _place_inset(view: View, truth: TruthGeometry) -> tuple[int, int, int, int]:
        """The candidate place of the close-up that covers the fewest points of the scene."""
        pts = np.array([view.px(p) for p in _densify(truth["segments"])])

        def covered(box: tuple[int, int, int, int]) -> int:
            left, top, w, h = box
            inside = ((pts[:, 0] > left - PAD) & (pts[:, 0] < left + w + PAD)
                      & (pts[:, 1] > top - PAD) & (pts[:, 1] < top + h + PAD))
            return int(np.sum(inside))

        return min(_inset_boxes(), key=covered)  # the first of the least covered

    def draw(self, env: Drawable) -> np.ndarray | None:
        """Draw one frame of ``env`` (the unwrapped environment); an RGB array in rgb_array
        mode, None in human mode."""
        if env.world is None:
            raise RuntimeError("call reset() before render()")
        pg = self.pygame
        if self.clock is None or (self.mode == "human" and self.screen is None):
            self._setup()
        surf = pg.Surface((WIDTH, HEIGHT))
        surf.fill(BACKGROUND)
        truth = truth_geometry(env)
        ghost = ghost_of(env)
        view, zoom = self._fit(env, truth)
        load = load_of(env)[0]
        colour = load_colour(load)
        self._scene(surf, view, env, truth, ghost, colour, labels=not self.show_inset)
        if self.show_inset:
            self._inset(surf, view, zoom, env, truth, ghost, colour)
        self._header(surf, env, load, ghost is not None)
        self._legend(surf)
        if self.mode == "human":
            assert self.screen is not None and self.clock is not None  # _setup made them
            self.screen.blit(surf, (0, 0))
            pg.event.pump()
            self.clock.tick(self.fps)
            pg.display.flip()
            return None
        rgb = np.frombuffer(pg.image.tobytes(surf, "RGB"), np.uint8)
        return rgb.reshape(HEIGHT, WIDTH, 3).copy()

    def _inset(self, surf: pygame.Surface, view: View, zoom: View, env: Drawable,
               truth: TruthGeometry, ghost: GhostGeometry | None, colour: Colour) -> None:
        """The object's close-up (``zoom``), with its frame drawn in the scene (``view``) where
        it looks."""
        pg = self.pygame
        left, top, w, h = self.inset_box
        a, b = (view.px(zoom.world(corner)) for corner in ((0, 0), (w, h)))
        pg.draw.rect(surf, MUTED, pg.Rect(min(a[0], b[0]), min(a[1], b[1]), abs(b[0] - a[0]),
                                          abs(b[1] - a[1])), 1)
        sub = pg.Surface((w, h))
        sub.fill(BACKGROUND)
        self._scene(sub, zoom, env, truth, ghost, colour, labels=True)
        pg.draw.rect(sub, PANEL, (0, 0, w, LABEL_SIZE + 2))
        self._text(sub, f"object close-up, x{zoom.scale / view.scale:.1f}", (6, 3), MUTED,
                   small=True)
        pg.draw.rect(sub, MUTED, (0, 0, w, h), 1)
        surf.blit(sub, (left, top))

    def _scene(self, surf: pygame.Surface, view: View, env: Drawable, truth: TruthGeometry,
               ghost: GhostGeometry | None, colour: Colour, labels: bool) -> None:
        rods = world_of(env).world_rods()
        names: list[Label] = []
        self._arms(surf, view, env, rods)
        self._object(surf, view, truth, colour, names)
        if ghost is not None:
            self._ghost(surf, view, ghost)
        self._grasps(surf, view, truth, names)
        if labels:
            centre = np.array(view.px(truth["object_points"].mean(axis=0)))
            self._labels(surf, names, centre)

    def _labels(self, surf: pygame.Surface, names: list[Label], centre: np.ndarray) -> None:
        """Each label beside its point, away from the object's centre, clear of the others.

        ``names`` holds (text, pixel point, hint direction, fixed): a fixed label goes along its
        hint (a slide's normal), the others away from the centre (along the hint if at it).
        """
        if self.fonts is None:
            return
        taken: list[pygame.Rect] = []
        for text, point, hint, fixed in names:
            p = np.asarray(point, float)
            away = p - centre
            if fixed or np.hypot(*away) < 1.0:  # along the hint, on the side away from the centre
                away = hint if np.dot(hint, away) >= 0 else -hint
            base = math.atan2(away[1], away[0])
            w, h = self.fonts[1].size(text)
            for turn in (0.0, 0.6, -0.6, 1.2, -1.2, 1.8, -1.8, math.pi):
                a = base + turn
                cx = p[0] + (LABEL_GAP + w / 2) * math.cos(a)
                cy = p[1] + (LABEL_GAP + h / 2) * math.sin(a)
                rect = self.pygame.Rect(int(cx - w / 2), int(cy - h / 2), w, h)
                if rect.collidelist(taken) < 0:
                    break
            taken.append(rect.inflate(4, 2))
            self._text(surf, text, rect.topleft, small=True, boxed=True)

    def _arms(self, surf: pygame.Surface, view: View, env: Drawable,
              rods: list[list[FloatArray]]) -> None:
        px = view.px
        pas = partition_of(env).astype(bool)
        for k in range(2):  # ground marks under the bases
            x, y = px(env.robot.bases[k][:2])
            self._line(surf, MUTED, (x - 14, y + 9), (x + 14, y + 9), 3)
            for i in range(-2, 3):
                self._line(surf, MUTED, (x + 6 * i, y + 10), (x + 6 * i - 5, y + 16), 1)
        for k in range(4):  # each arm link's first rod
            a, b = rods[k][0]
            self._line(surf, ARM, px(a), px(b), ARM_WIDTH)
        for k in range(4):  # joint k sits at the start of link k
            centre = px(rods[k][0][0])
            if pas[k]:
                self._disc(surf, centre, JOINT_RADIUS, INK)
            else:
                self._disc(surf, centre, JOINT_RADIUS, BACKGROUND, INK)

    def _object(self, surf: pygame.Surface, view: View, truth: TruthGeometry, colour: Colour,
                names: list[Label]) -> None:
        """The material coloured by load, sliding joints' tracks under it, joint marks on it."""
        px = view.px
        for joint in truth["joints"]:
            if isinstance(joint, SlideMark):  # the track, fixed to the link before the joint,
                self._line(surf, TRACK, px(joint.point), px(joint.rail[1]),  # to its far stop
                           TRACK_WIDTH)
        for a, b in truth["material"]:
            self._line(surf, colour, px(a), px(b), OBJECT_WIDTH)
        for j, joint in enumerate(truth["joints"]):
            if isinstance(joint, PivotMark):
                c = px(joint.point)
                self._disc(surf, c, MARK_RADIUS + 1, BACKGROUND, colour)
                self._disc(surf, c, 2, INK)
                names.append((f"J{j + 1} R", c, np.array([0.0, 1.0]), False))
                continue
            axis = joint.axis
            normal = np.array([axis[1], axis[0]])  # a slide's normal in pixels (y down)
            lo, hi = (px(p) for p in joint.rail)
            for stop in (lo, hi):
                self._stop(surf, stop, axis)
            self._line(surf, RAIL, px(joint.point), hi, RAIL_WIDTH)
            self._carriage(surf, px(joint.carriage), axis, colour)
            self._disc(surf, px(joint.point), 3, RAIL)
            names.append((f"J{j + 1} P", ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2), normal,
                          True))

    def _stop(self, surf: pygame.Surface, centre: Point, axis: np.ndarray) -> None:
        """A travel stop: a short bar across the rail."""
        nx, ny = axis[1], axis[0]
        h = CARRIAGE[1] + 3
        self._line(surf, RAIL, (centre[0] - h * nx, centre[1] - h * ny),
                   (centre[0] + h * nx, centre[1] + h * ny), 3)

    def _carriage(self, surf: pygame.Surface, centre: Point, axis: np.ndarray,
                  colour: Colour) -> None:
        """The slider: a box along the rail at the joint's current travel."""
        ux, uy = axis[0], -axis[1]
        nx, ny = -uy, ux
        (hl, hw), (cx, cy) = CARRIAGE, centre
        poly = [(cx + s * hl * ux + t * hw * nx, cy + s * hl * uy + t * hw * ny)
                for s, t in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        self.gfx.filled_polygon(surf, poly, BACKGROUND)
        self.pygame.draw.polygon(surf, colour, poly, 3)

    def _grasps(self, surf: pygame.Surface, view: View, truth: TruthGeometry,
                names: list[Label]) -> None:
        for k, pose in enumerate(truth["grasps"]):
            c = np.array(view.px(pose[:2]))
            u = np.array([math.cos(pose[2]), -math.sin(pose[2])])
            n = np.array([-u[1], u[0]])
            corners = [c + GRASP_SIZE * (s * u + t * n)
                       for s, t in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
            self.pygame.draw.polygon(surf, GRASP, corners, 2)
            self._line(surf, GRASP, c, c + 2 * GRASP_SIZE * u, 2)
            names.append((f"G{k + 1}", c, -n, False))

    def _ghost(self, surf: pygame.Surface, view: View, ghost: GhostGeometry) -> None:
        px = view.px
        self._dashed(surf, GHOST, [px(p) for p in ghost["skeleton"]], GHOST_WIDTH)
        r = MARK_RADIUS + 4
        for kind, point in ghost["joints"]:
            c = px(point)
            if kind == "R":
                self._ring(surf, c, r, GHOST)
            else:
                self.pygame.draw.polygon(surf, GHOST, [(c[0], c[1] - r), (c[0] + r, c[1]),
                                                       (c[0], c[1] + r), (c[0] - r, c[1])], 2)
        end = px(ghost["end"])
        for s in (1, -1):  # a cross where the estimate puts grasp 2
            self._line(surf, GHOST, (end[0] - 7, end[1] - 7 * s), (end[0] + 7, end[1] + 7 * s), 2)

    def close(self) -> None:
        if self.screen is not None and self.mode == "human":
            self.pygame.display.quit()
        self.screen = None


def _densify(segments: Sequence[ArrayLike]) -> FloatArray:
    """``SEGMENT_SAMPLES`` evenly spaced points on each (2, 2) segment."""
    u = np.linspace(0.0, 1.0, SEGMENT_SAMPLES)[:, None]
    return np.vstack([a + u * (b - a) for a, b in (np.asarray(s, float) for s in segments)])


