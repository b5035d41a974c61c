"""Drawings of the systems with matplotlib (imported lazily).

``draw_pendulum`` and ``draw_cartpole`` draw one state onto a given axes;
:class:`FrameRenderer` turns them into RGB arrays on an off-screen Agg
canvas, which is what the Gymnasium environments return from ``render()``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["FrameRenderer", "draw_cartpole", "draw_pendulum"]

_ROD = "#1f3b73"
_SPRING = "#c0392b"
_TARGET = "#27ae60"


def _zigzag(start, end, coils: int = 8, width: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Points of a zig-zag spring from ``start`` to ``end`` (2,) with short straight ends."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.hypot(*axis))
    if length < 1e-12:
        return np.array([start[0], end[0]]), np.array([start[1], end[1]])
    along = axis / length
    normal = np.array([-along[1], along[0]])
    s = np.concatenate([[0.0, 0.1], np.linspace(0.1, 0.9, 2 * coils + 1)[1:-1], [0.9, 1.0]])
    offset = np.zeros_like(s)
    offset[2:-2] = width * np.where(np.arange(s.size - 4) % 2 == 0, 1.0, -1.0)
    pts = start + np.outer(s * length, along) + np.outer(offset, normal)
    return pts[:, 0], pts[:, 1]


def _target(ax, xy) -> None:
    ax.plot(*xy, marker="x", color=_TARGET, markersize=10, mew=2, zorder=6)


def draw_pendulum(ax, x: np.ndarray, cfg: Any) -> None:
    """Draw the pendulum at ``x = [dphi, phi]``, with its spring when ``cfg.k > 0``."""
    from matplotlib.patches import Circle

    phi, l = float(x[1]), cfg.l
    tip = np.array([l * np.sin(phi), -l * np.cos(phi)])
    top = 1.45 * l
    ax.set_xlim(-1.4 * l, 1.4 * l)
    ax.set_ylim(-1.3 * l, 1.6 * l)
    ax.set_aspect("equal")
    ax.axis("off")
    _target(ax, (0.0, l))
    if cfg.k > 0:
        rest = l * np.cos(cfg.delta)
        plate_y = max(rest, tip[1])
        half = l * np.sin(cfg.delta)
        ax.plot([-half, half], [top, top], color="k", lw=3)
        ax.plot(*_zigzag((0.0, top), (0.0, plate_y), coils=7, width=0.06 * l), color=_SPRING, lw=2)
        ax.plot([-half, half], [plate_y, plate_y], color=_SPRING, lw=4, solid_capstyle="butt")
    ax.plot([0.0, tip[0]], [0.0, tip[1]], color=_ROD, lw=6, solid_capstyle="round", zorder=3)
    ax.add_patch(Circle(tip, 0.07 * l, color=_ROD, zorder=4))
    ax.add_patch(Circle((0.0, 0.0), 0.04 * l, color="k", zorder=5))


def draw_cartpole(ax, x: np.ndarray, cfg: Any) -> None:
    """Draw the cart-pole at ``x = [x_c, dx_c, dtheta, theta]``, band when ``cfg.k > 0``."""
    from matplotlib.patches import Rectangle

    xc, th, l = float(x[0]), float(x[3]), cfg.l
    tip = np.array([xc + l * np.sin(th), -l * np.cos(th)])
    cart_w, cart_h = 0.3, 0.14
    ax.set_xlim(-2.0, 2.0)
    ax.set_ylim(-0.9, 0.9)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.plot([-2.0, 2.0], [-cart_h / 2 - 0.01] * 2, color="0.4", lw=2, zorder=0)
    ax.plot([0.0], [-cart_h / 2 - 0.04], marker="^", color="0.2", markersize=9, zorder=1)
    _target(ax, (0.0, l))
    if cfg.k > 0:
        ax.plot(*_zigzag((0.0, 0.0), (xc, 0.0), coils=9, width=0.03), color=_SPRING, lw=2, zorder=1)
    ax.add_patch(
        Rectangle((xc - cart_w / 2, -cart_h / 2), cart_w, cart_h, fc="0.75", ec="k", zorder=2)
    )
    ax.plot([xc, tip[0]], [0.0, tip[1]], color=_ROD, lw=5, solid_capstyle="round", zorder=3)
    ax.plot([xc], [0.0], marker="o", color="k", markersize=5, zorder=4)


class FrameRenderer:
    """Render states to ``(H, W, 3)`` uint8 arrays with an off-screen Agg canvas.

    Args:
        draw: ``draw_pendulum`` or ``draw_cartpole``.
        cfg: the system configuration passed on to ``draw``.
        size: figure size in inches; ``dpi`` pixels per inch.
    """

    def __init__(self, draw: Callable, cfg: Any, size: tuple[float, float], dpi: int = 100):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self._draw, self._cfg = draw, cfg
        self._fig = Figure(figsize=size, dpi=dpi)
        self._canvas = FigureCanvasAgg(self._fig)
        self._ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The picture of state ``x`` as a new RGB array."""
        self._ax.clear()
        self._draw(self._ax, x, self._cfg)
        self._canvas.draw()
        return np.array(self._canvas.buffer_rgba())[:, :, :3]
