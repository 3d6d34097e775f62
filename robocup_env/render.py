"""pygame renderer. It only reads state; observations never come from here.

``Renderer.draw(env, overlays)`` paints carpet, lines, centre circle, penalty areas and
marks, goals, robots in team colours with heading and number, camera cones, the ball,
each robot's current detections as white crosses (placed with the robot's true pose,
as in the source study), score and clock. Overlays (estimator wrappers) then draw on a
:class:`Canvas` in field coordinates.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Callable, Iterable

import numpy as np

from .config import RoboCupConfig
from .field import Field

if TYPE_CHECKING:  # pragma: no cover
    from .match import RoboCupEnv

try:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "rendering needs pygame; install it with `pip install robocup[render]` (pygame-ce)"
    ) from exc

__all__ = ["Renderer", "Canvas"]

BLUE = (40, 90, 230)
RED = (220, 40, 40)
CARPET = (30, 130, 50)
WHITE = (245, 245, 245)
BALL = (255, 140, 0)
HUD = (20, 20, 20)
_HUD_HEIGHT = 36


class Canvas:
    """Field-frame drawing on a pygame surface.

    Args:
        surface: the target surface.
        config: match configuration (carpet size).
        scale: pixels per metre.
        top: pixel row of the carpet's upper edge.
    """

    def __init__(self, surface, config: RoboCupConfig, scale: float, top: int) -> None:
        self.surface = surface
        self.scale = scale
        self.top = top
        self._cx = config.field.carpet_half_length * scale
        self._cy = top + config.field.carpet_half_width * scale

    def px(self, x: float, y: float) -> tuple[int, int]:
        """Pixel of a field point (+y is up on screen)."""
        return int(round(self._cx + x * self.scale)), int(round(self._cy - y * self.scale))

    def line(self, a, b, color=WHITE, width_m: float = 0.03) -> None:
        pygame.draw.line(self.surface, color, self.px(*a), self.px(*b), max(1, int(width_m * self.scale)))

    def point(self, x: float, y: float, color=WHITE, radius_m: float = 0.05) -> None:
        pygame.draw.circle(self.surface, color, self.px(x, y), max(1, int(radius_m * self.scale)))

    def cross(self, x: float, y: float, color=WHITE, size_m: float = 0.08) -> None:
        s = size_m
        self.line((x - s, y - s), (x + s, y + s), color, 0.02)
        self.line((x - s, y + s), (x + s, y - s), color, 0.02)

    def ellipse(self, mean, cov, color=WHITE, sigmas: float = 2.0) -> None:
        """Outline of the ``sigmas``-sigma ellipse of a 2-D Gaussian (field frame, m)."""
        cov = np.asarray(cov, dtype=float)[:2, :2]
        w, v = np.linalg.eigh(0.5 * (cov + cov.T))
        w = np.sqrt(np.maximum(w, 0.0)) * sigmas
        t = np.linspace(0, 2 * np.pi, 36)
        pts = (v @ (w[:, None] * np.stack([np.cos(t), np.sin(t)]))).T + np.asarray(mean[:2], dtype=float)
        if w.max() * self.scale < 1.0:
            self.point(mean[0], mean[1], color, 0.02)
            return
        pygame.draw.lines(self.surface, color, True, [self.px(px, py) for px, py in pts], 2)


class Renderer:
    """Draws an env's state to a surface (``rgb_array``) or a window (``human``).

    Args:
        config: match configuration.
        field: its geometry.
        mode: ``"human"`` or ``"rgb_array"``.
        scale: pixels per metre (default 80).
    """

    def __init__(self, config: RoboCupConfig, field: Field, mode: str, scale: float = 80.0) -> None:
        self.config, self.field, self.mode, self.scale = config, field, mode, scale
        fc = config.field
        self.size = (int(round(2 * fc.carpet_half_length * scale)),
                     int(round(2 * fc.carpet_half_width * scale)) + _HUD_HEIGHT)
        pygame.init()
        if mode == "human":
            self.window = pygame.display.set_mode(self.size)
            pygame.display.set_caption("robocup")
            self.clock = pygame.time.Clock()
        else:
            self.window = None
            self.clock = None
        self.surface = pygame.Surface(self.size)
        self.font = pygame.font.Font(None, 24)
        self.small = pygame.font.Font(None, 18)
        self._background = self._draw_field()

    def _draw_field(self):
        surf = pygame.Surface(self.size)
        surf.fill(HUD)
        canvas = Canvas(surf, self.config, self.scale, _HUD_HEIGHT)
        fc = self.config.field
        pygame.draw.rect(surf, CARPET, pygame.Rect(0, _HUD_HEIGHT, self.size[0], self.size[1] - _HUD_HEIGHT))
        for a, b in self.field.line_segments():
            canvas.line(a, b, WHITE, fc.line_width)
        cx, cy = canvas.px(0, 0)
        pygame.draw.circle(surf, WHITE, (cx, cy), int(fc.center_circle_radius * self.scale),
                           max(1, int(fc.line_width * self.scale)))
        for lm in self.field.landmarks:
            if lm.type in ("penalty_mark", "center_spot"):
                canvas.point(lm.x, lm.y, WHITE, 0.05)
        gy, depth = fc.goal_width / 2, fc.goal_depth
        for sx in (1, -1):
            x0, x1 = sx * fc.half_length, sx * (fc.half_length + depth)
            for a, b in (((x0, gy), (x1, gy)), ((x1, gy), (x1, -gy)), ((x1, -gy), (x0, -gy))):
                canvas.line(a, b, (200, 200, 200), 0.03)
            for sy in (1, -1):
                canvas.point(x0, sy * gy, (255, 255, 255), fc.goal_post_diameter / 2 + 0.01)
        return surf

    def draw(self, env: "RoboCupEnv", overlays: Iterable[Callable] = ()):
        surf = self.surface
        surf.blit(self._background, (0, 0))
        canvas = Canvas(surf, self.config, self.scale, _HUD_HEIGHT)
        state = env.truth()
        cfg = self.config
        heads = env.head_yaws()
        blue = cfg.team_signs > 0
        numbers = [a.rsplit("_", 1)[1] for a in env.possible_agents]
        cone = pygame.Surface(self.size, pygame.SRCALPHA)
        cone_canvas = Canvas(cone, cfg, self.scale, _HUD_HEIGHT)
        for i, (x, y, th) in enumerate(state.poses):
            a = th + heads[i]
            r = cfg.camera.robot_range
            fan = [cone_canvas.px(x, y)] + [
                cone_canvas.px(x + r * math.cos(a + t), y + r * math.sin(a + t))
                for t in np.linspace(-cfg.camera.fov / 2, cfg.camera.fov / 2, 12)
            ]
            col = BLUE if blue[i] else RED
            pygame.draw.polygon(cone, (*col, 28), fan)
        surf.blit(cone, (0, 0))
        # detections as white crosses at the true pose of their observer
        for i, agent in enumerate(env.possible_agents):
            frame = env.camera_frame(agent)
            x, y, th = state.poses[i]
            for d in frame.detections:
                if d.frame == "field":
                    canvas.cross(d.position[0], d.position[1])
                else:
                    canvas.cross(x + d.range * math.cos(th + d.bearing), y + d.range * math.sin(th + d.bearing))
        for i, (x, y, th) in enumerate(state.poses):
            col = BLUE if blue[i] else RED
            pygame.draw.circle(surf, col, canvas.px(x, y), int(cfg.robot.radius * self.scale))
            pygame.draw.circle(surf, WHITE, canvas.px(x, y), int(cfg.robot.radius * self.scale), 1)
            tip = (x + cfg.robot.radius * math.cos(th), y + cfg.robot.radius * math.sin(th))
            canvas.line((x, y), tip, WHITE, 0.04)
            label = self.small.render(numbers[i], True, WHITE)
            px, py = canvas.px(x, y)
            surf.blit(label, (px - label.get_width() // 2, py - label.get_height() // 2))
        bx, by = state.ball[:2]
        pygame.draw.circle(surf, BALL, canvas.px(bx, by), max(3, int(cfg.ball.radius * self.scale)))
        for draw in overlays:
            draw(canvas)
        minutes, seconds = divmod(state.time, 60.0)
        hud = self.font.render(f"blue {state.score[0]} : {state.score[1]} red    {int(minutes):02d}:{seconds:04.1f}",
                               True, WHITE)
        surf.blit(hud, (10, (_HUD_HEIGHT - hud.get_height()) // 2))
        if self.mode == "human":
            pygame.event.pump()
            self.window.blit(surf, (0, 0))
            pygame.display.flip()
            self.clock.tick(env.metadata["render_fps"])
            return None
        return np.transpose(pygame.surfarray.array3d(surf), (1, 0, 2)).copy()

    def close(self) -> None:
        if self.window is not None:
            pygame.display.quit()
            self.window = None
