"""pygame rendering: the arms, the true object, the estimate as a ghost and the interaction force.

pygame is imported lazily (the ``render`` extra); only ``pygame.display`` is initialized.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.error import DependencyNotInstalled

from ..constants import N_JOINTS

SIZE = 600
"""Window size (pixels)."""

SCALE = 300.0
"""Pixels per metre."""

ORIGIN = (300, 480)
"""Pixel position of the world origin (between the arm bases)."""


class Renderer:
    def __init__(self, mode: str, fps: int) -> None:
        try:
            import pygame
        except ImportError as err:
            raise DependencyNotInstalled(
                "pygame is not installed; install the render extra: "
                'pip install "kinexplore[render]"'
            ) from err
        self.pygame, self.mode, self.fps = pygame, mode, fps
        self.screen: Any = None  # a pygame Surface (pygame is untyped), made at the first draw
        self.clock: Any = None

    def _px(self, p) -> tuple[int, int]:
        return (int(ORIGIN[0] + SCALE * p[0]), int(ORIGIN[1] - SCALE * p[1]))

    def draw(self, env):
        pg = self.pygame
        if self.screen is None:
            if self.mode == "human":
                pg.display.init()
                self.screen = pg.display.set_mode((SIZE, SIZE))
            else:
                self.screen = pg.Surface((SIZE, SIZE))
            self.clock = pg.time.Clock()
        surf = pg.Surface((SIZE, SIZE))
        surf.fill((250, 250, 250))
        world = env.world
        rods = world.world_rods()
        for k in range(N_JOINTS):  # arm links, one per joint (their first rod)
            a, b = rods[k][0]
            pg.draw.line(surf, (60, 90, 160), self._px(a), self._px(b), 8)
            pg.draw.circle(surf, (30, 30, 30), self._px(a), 5)
        load = min(1.0, max(env._peak[0] / env.damage_force, env._peak[1] / env.damage_torque))
        colour = (int(200 * load) + 40, 120 - int(80 * load), 40)
        obj = [rods[1][1]] + [r[0] for r in rods[4:]] + ([rods[3][1]] if env.linkage.p else [])
        for a, b in obj:
            pg.draw.line(surf, colour, self._px(a), self._px(b), 5)
        self._ghost(surf, env)
        if self.mode == "human":
            self.screen.blit(surf, (0, 0))
            pg.event.pump()
            self.clock.tick(self.fps)
            pg.display.flip()
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def _ghost(self, surf, env) -> None:
        """The belief's estimate drawn from arm 1's grasp frame, joints fitted to the pose."""
        belief = env.backend.belief
        if belief.structure is None:
            return
        from ..identification import fit_joints
        from ..identification.chain import chain_model
        from .linkage import Linkage, link_frames

        model = chain_model(belief.structure)
        x = np.array([belief.estimate[n] for n in model.param_names])
        z = env.robot.relative_pose(env.world.joint_positions())
        try:
            q = fit_joints(belief.structure, x, z[None, :])[0] if model.p else np.zeros(0)
            limits = tuple((v - 1.0, v + 1.0) for v in q)
            ghost = Linkage(belief.structure, dict(zip(model.param_names, x, strict=True)),
                            limits, tuple(q))
            grasp0 = env.robot.end_effectors(env.world.joint_positions())[0]
            frames = link_frames(ghost, grasp0, q)
        except (ValueError, np.linalg.LinAlgError):
            return
        for a, b in frames.segments:
            self.pygame.draw.line(surf, (160, 160, 160), self._px(a), self._px(b), 2)

    def close(self) -> None:
        if self.screen is not None and self.mode == "human":
            self.pygame.display.quit()
        self.screen = None
