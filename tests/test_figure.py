"""Fig. 5 renderer: file produced, size, expected colours."""

from __future__ import annotations

import numpy as np
from PIL import Image

from navigation import figure


def colours(path) -> set[tuple[int, int, int]]:
    image = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3)
    return set(map(tuple, np.unique(image, axis=0).tolist()))


def test_render_run_png(tmp_path):
    h, w = 40, 60
    rows, cols = np.mgrid[:h, :w]
    field = np.hypot(rows - 30, cols - 50).astype(np.float32) * 0.1
    blocked = np.zeros((h, w), bool)
    blocked[:, 20] = True
    field[blocked] = np.inf
    field[:5, :5] = np.inf  # not reached, but free
    route = np.array([[1.0, 1.0], [3.0, 2.0], [5.05, 3.05]])
    points = np.array([[1.0, 1.1], [2.0, 1.6], [3.0, 2.2], [4.0, 2.6]])
    owners = ["follow-gradient", "vff", "vff", "follow-gradient"]
    path = tmp_path / "run.png"
    size = figure.render_run_png(path, field, 0.1, (0.0, 0.0), route, points, owners,
                                 goal=(5.05, 3.05), blocked=blocked)
    assert size[0] >= 800 and size == Image.open(path).size
    found = colours(path)
    for colour in (figure.ROUTE, figure.FOLLOW, figure.VFF, figure.GOAL, figure.BLOCKED,
                   figure.UNREACHED):
        assert colour in found, colour
    image = np.asarray(Image.open(path).convert("RGB"))
    scale = size[0] // w
    # darker = higher: the far corner (row 0, col 59 → image bottom right) vs near the goal
    low = image[(h - 1 - 30) * scale + 1, 45 * scale + 1]
    high = image[(h - 1 - 0) * scale + 1, 59 * scale - 2]
    assert low[0] == low[1] == low[2] and high[0] == high[1] == high[2]
    assert int(high[0]) < int(low[0])
    # the blocked column is black from top to bottom, drawn at the right place
    assert (image[:, 20 * scale + scale // 2] == 0).all(axis=1).mean() > 0.9


def test_without_blocked_mask_all_non_finite_is_black(tmp_path):
    field = np.ones((10, 10), np.float32)
    field[2, 3] = np.inf
    path = tmp_path / "f.png"
    figure.render_run_png(path, field, 0.1, (0.0, 0.0), None)
    assert figure.BLOCKED in colours(path) and figure.UNREACHED not in colours(path)
