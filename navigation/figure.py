"""The paper's Fig. 5: distance field in grey, reference route, where each controller drove.

Grey: darker = higher field value; blocked cells black; cells the wave did not reach white.
Yellow: reference route. Green: points driven by Follow-Gradient; orange: by VFF (any other
owner: blue). Red ring: the goal. Small maps are upscaled so the image is >= ~800 px wide.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from os import PathLike

import numpy as np
from PIL import Image, ImageDraw

from navigation.grid import Origin

ROUTE = (255, 215, 0)
FOLLOW = (0, 180, 0)
VFF = (255, 140, 0)
OTHER = (40, 90, 255)
GOAL = (220, 0, 0)
BLOCKED = (0, 0, 0)
UNREACHED = (255, 255, 255)
MIN_WIDTH = 800  # px
OWNER_COLOURS = {"follow-gradient": FOLLOW, "vff": VFF}


def field_image(field: np.ndarray, blocked: np.ndarray | None = None) -> np.ndarray:
    """uint8 RGB (H, W, 3), row 0 at the TOP (image order) of a field with row 0 at the
    bottom: grey 235 (lowest) → 40 (highest); non-finite black, or white where not
    ``blocked`` when a blocked mask is given."""
    field = np.asarray(field, np.float64)
    finite = np.isfinite(field)
    grey = np.zeros(field.shape)
    if finite.any():
        low, high = field[finite].min(), field[finite].max()
        scale = (field - low) / (high - low) if high > low else np.zeros(field.shape)
        grey = np.where(finite, 235.0 - 195.0 * scale, 0.0)
    rgb = np.repeat(grey[:, :, None], 3, axis=2).astype(np.uint8)
    if blocked is None:
        rgb[~finite] = BLOCKED
    else:
        blocked = np.asarray(blocked, bool)
        rgb[~finite & ~blocked] = UNREACHED
        rgb[blocked] = BLOCKED
    return rgb[::-1]


def render_run_png(path: str | PathLike[str], field: np.ndarray, resolution: float,
                   origin: Origin, route: np.ndarray | None,
                   points_xy: np.ndarray | None = None,
                   point_owner: Sequence[str] | None = None,
                   goal: tuple[float, float] | None = None,
                   blocked: np.ndarray | None = None) -> tuple[int, int]:
    """Write the figure to ``path`` (PNG) and return its (width, height) in px.

    ``field``: (H, W) row 0 at the bottom; ``route``, ``points_xy``: (N, 2) world m;
    ``point_owner``: one schema name per point ("follow-gradient" green, "vff" orange,
    other blue; None: all green); ``blocked``: optional bool (H, W) of obstacle/impassable
    cells so unreached free cells can be drawn white.
    """
    h, w = np.asarray(field).shape
    scale = max(1, math.ceil(MIN_WIDTH / w))
    image = Image.fromarray(field_image(field, blocked), "RGB")
    image = image.resize((w * scale, h * scale), Image.NEAREST)
    draw = ImageDraw.Draw(image)

    def to_px(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, np.float64).reshape(-1, 2)
        px = (xy[:, 0] - origin[0]) / resolution * scale
        py = (h - (xy[:, 1] - origin[1]) / resolution) * scale
        return np.column_stack((px, py))

    if route is not None and len(route) > 1:
        draw.line([tuple(p) for p in to_px(route)], fill=ROUTE, width=max(2, scale))
    if points_xy is not None and len(points_xy):
        owners = point_owner if point_owner is not None else ["follow-gradient"] * len(points_xy)
        radius = max(1.5, scale * 0.6)
        for (px, py), owner in zip(to_px(points_xy), owners, strict=True):
            colour = OWNER_COLOURS.get(owner, OTHER)
            draw.ellipse((px - radius, py - radius, px + radius, py + radius), fill=colour)
    if goal is not None:
        gx, gy = to_px(np.array(goal))[0]
        radius = max(6, 3 * scale)
        draw.ellipse((gx - radius, gy - radius, gx + radius, gy + radius), outline=GOAL,
                     width=max(2, scale))
    image.save(path, format="PNG")
    return image.size
